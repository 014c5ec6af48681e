"""The live session: one object owns the running simulation; adapters drive it.

:class:`LiveSession` holds the current (edited) scenario and a fleet that flies on
past its outcome, play / pause / time scale, the flown trajectory and the events,
behind one lock. The viewer and the API are two adapters on it: they call its
commands and read :meth:`LiveSession.state`, or subscribe to the states it
publishes. Neither imports the other.

It is composed of parts with one job each: the flight (:mod:`.flight`: the fleet and
what it logged), the timeline and the replay (:mod:`.timeline`), the edit history
(:mod:`.history`), the ghost (:mod:`.ghost`), the state view (:mod:`.view`), the
subscribers (:mod:`.hub`) and the real-time loop with the kernel's warm-up
(:mod:`.runner`). Every command ends the same way (:func:`_publishing`): a snapshot
under the lock, published outside it.

Edits are applied between control periods, so the guidance sees an edit at its next
update, at most one control period later. A flight ends at its outcome (arrived,
collided, stuck or timeout): the session pauses, and Play flies again from the start.
:meth:`LiveSession.scrub` shows the state at an earlier time (paused); Play returns to
the present; :meth:`LiveSession.branch` flies on from the scrubbed state (the scene as
it is now), dropping the history after it. A stored run can be replayed read-only
(:meth:`LiveSession.replay`): it is flown to its end at once and Play moves the time
cursor through it. Every edit can be undone and redone; a drag is one edit. The ghost
(:meth:`LiveSession.set_ghost`) is a second vehicle flying another law through the same
scene at the same time. A scene of several vehicles flies as it does headless; one of its
vehicles is selected (:meth:`LiveSession.select_vehicle`) and its starts, targets and
number are edited like obstacles (:mod:`.vehicles`).

:class:`LiveSession` is longer than its parts (about 450 lines) because it is the session's
one entry point, for the viewer and the API (:class:`~.calls.SessionCalls`): some thirty
commands and readers, each a docstring and a few lines that check, delegate to the parts
and publish.
"""

from __future__ import annotations

import functools
import inspect
import math
import threading
from collections.abc import Callable
from dataclasses import replace
from typing import Any, Concatenate, ParamSpec, cast

from ..core import Event, Obstacle, Scenario, Trajectory, validate
from ..core.simulate import obstacle_displacement
from ..errors import InvalidInput, NotFound
from ..export import Flight as FlightExport
from .flight import Flight
from .ghost import Ghost
from .history import EditHistory
from .hub import Subscribers
from .runner import Runner, Warmup
from .schema import SessionPublic
from .timeline import FRAME_RATE, Frame, Timeline
from .vehicles import index_of, restarts, with_start, with_target, with_vehicle, without_vehicle
from .view import Facts, StateView

__all__ = ["LiveSession", "FRAME_RATE"]

Vec3 = tuple[float, float, float]
_P = ParamSpec("_P")


def _publishing(command: Callable[Concatenate[LiveSession, _P], None]
                ) -> Callable[Concatenate[LiveSession, _P], SessionPublic]:
    """The ending of every command that changes what is shown: the command runs under the
    session's lock, the state after it is taken under the same lock, published outside it
    (the viewer draws it) and returned."""

    @functools.wraps(command)
    def run(self: LiveSession, *args: _P.args, **kwargs: _P.kwargs) -> SessionPublic:
        with self._lock:
            command(self, *args, **kwargs)
            state = self._snapshot()
        return self._subscribers.publish(state)

    # its signature says what it returns (the calls the API makes are compared with theirs)
    signature = inspect.signature(command, eval_str=True).replace(return_annotation=SessionPublic)
    setattr(run, "__signature__", signature)  # noqa: B010 - a function's attribute mypy does not know
    return run


class LiveSession:
    """The running simulation, shared by the viewer and the API.

    Args:
        scenario: The scenario to start with (validated here).
        max_obstacles: Obstacle slots, room for live additions.
        history: Seconds of flown history kept (trajectory samples and timeline frames).
        max_events: Events kept.
        publish_rate: States published to subscribers per wall-clock second [Hz].
    """

    MIN_TIME_SCALE = 0.1
    MAX_TIME_SCALE = 10.0

    def __init__(self, scenario: Scenario, *, max_obstacles: int = 32, history: float = 900.0,
                 max_events: int = 2000, publish_rate: float = 60.0) -> None:
        self._lock = threading.RLock()
        self._max_obstacles = max_obstacles
        self._playing = False
        self._time_scale = 1.0
        self._sim_debt = 0.0
        self._version = 0
        self._epoch = 0
        self._flight = Flight(max_obstacles, history, max_events)
        self._timeline = Timeline(history)
        self._history = EditHistory()
        self._ghost = Ghost()
        self._selected: str | None = None
        """The selected vehicle's id in a scene of several (None: the first)."""
        self._view = StateView()
        self._subscribers = Subscribers()
        self._warmup = Warmup(lambda: self.scenario, self._publish_now)
        self._runner = Runner(self.tick, lambda: self._playing, self._publish_now,
                              self._warmup.warm_up, publish_rate)
        self._load(validate(scenario))

    # --- the flight -----------------------------------------------------------------

    def _load(self, scenario: Scenario) -> None:
        """Start ``scenario`` afresh (paused at its start)."""
        if scenario.vehicles:
            self._ghost.law = None  # a scene of several flies without a ghost
        self._flight.load(scenario, self._ghost.flown(scenario))
        self._sim_debt = 0.0
        self._timeline.restart(self._frame())
        self._version += 1
        self._epoch += 1

    def _frame(self) -> Frame:
        return Frame(self._flight.now(), self._flight.scenario, self._flight.save())

    def _advance_period(self) -> bool:
        """One control period; returns True if the flight ended in it (and pauses)."""
        f = self._flight
        before = f.all_done()
        f.advance_period()
        ended = not before and f.all_done()
        if ended or self._timeline.due(f.now()):
            self._timeline.record(self._frame())
        if ended:
            self._playing = False
        return ended

    def _check_writable(self) -> None:
        if self._timeline.replay is not None:
            raise InvalidInput("session", f"the replay of run {self._timeline.replay} is read-only: "
                                          "load a scenario to edit")

    # --- reading ------------------------------------------------------------------

    @property
    def ghost_law(self) -> str | None:
        """The law the ghost flies; None without a ghost."""
        with self._lock:
            return self._ghost.law

    @property
    def scenario(self) -> Scenario:
        """The current scenario, edits included."""
        with self._lock:
            return self._flight.scenario

    @property
    def max_obstacles(self) -> int:
        """Obstacle slots of the live session."""
        return self._max_obstacles

    @property
    def lock(self) -> threading.RLock:
        """The session's lock, for adapters that read several things at once."""
        return self._lock

    def state(self) -> SessionPublic:
        """A consistent snapshot of what is shown: the present, or the scrubbed time."""
        with self._lock:
            return self._snapshot()

    def _snapshot(self) -> SessionPublic:
        f, tl = self._flight, self._timeline
        facts = Facts(
            version=self._version, epoch=self._epoch, playing=self._playing,
            time_scale=self._time_scale, warnings=f.warnings, cursor=tl.cursor, live_t=f.now(),
            history_start=tl.start, replay=tl.replay, can_undo=self._history.can_undo,
            can_redo=self._history.can_redo, ghost_law=self._ghost.law,
            warming=not self._warmup.ready, selected=self._row(f.scenario))
        frame = tl.shown()
        if frame is not None:
            return self._view.build(frame.scenario, frame.flight, frame.t, f.events_until(frame.t),
                                    observed=False, facts=facts)
        return self._view.build(f.scenario, f.view(), f.now(), f.events_until(None),
                                observed=f.observed, facts=facts)

    def trajectory(self, since: float | None = None, until: float | None = None) -> Trajectory:
        """The flown trajectory since the last load or reset (bounded by ``history``); in a
        scene of several vehicles, the selected one's.

        Args:
            since: Only the samples at or after this simulated time [s].
            until: Only the samples at or before this simulated time [s].
        """
        with self._lock:
            return self._flight.trajectory(self._row(self._flight.scenario), since, until)

    def ghost_trajectory(self, since: float | None = None, until: float | None = None) -> Trajectory:
        """The ghost's flown trajectory, as :meth:`trajectory` (empty without a ghost)."""
        with self._lock:
            return self._flight.trajectory(1, since, until)

    def _row(self, sc: Scenario) -> int:
        """The fleet row of the selected vehicle in ``sc`` (the first if it has gone)."""
        return next((k for k, v in enumerate(sc.vehicles) if v.id == self._selected), 0)

    def flights(self, since: float | None = None, until: float | None = None) -> list[FlightExport]:
        """What the trajectory export holds: (label, law, trajectory) of the vehicle, and of
        the ghost when one flies, the trajectories as :meth:`trajectory` gives them; in a
        scene of several, of each vehicle, labelled by its id."""
        with self._lock:
            f = self._flight
            if f.scenario.vehicles:
                return [f.export(k, v.id, (v.controller or f.scenario.controller).law, since, until)
                        for k, v in enumerate(f.scenario.vehicles)]
            out = [f.export(0, "vehicle", f.scenario.controller.law, since, until)]
            if self._ghost.law is not None:
                out.append(f.export(1, "ghost", self._ghost.law, since, until))
            return out

    def flights_with_scenario(self) -> tuple[list[FlightExport], Scenario]:
        """:meth:`flights` and the scenario they were flown in, read together (a load in
        between would pair one scenario's samples with another's name and rate)."""
        with self._lock:
            return self.flights(), self._flight.scenario

    def vehicle_events(self) -> list[tuple[str, tuple[Event, ...]]]:
        """Each vehicle's events, by its label as :meth:`flights` gives it (the vehicle's, the
        ghost's when one flies; in a scene of several, each vehicle's by its id)."""
        with self._lock:
            f = self._flight
            events = f.events_until(None)
            if f.scenario.vehicles:
                return [(v.id, events[k]) for k, v in enumerate(f.scenario.vehicles)]
            out = [("vehicle", events[0])]
            if self._ghost.law is not None:
                out.append(("ghost", events[1]))
            return out

    def timeline(self) -> tuple[float, float]:
        """(earliest, latest) simulated time the timeline holds [s]."""
        with self._lock:
            return self._timeline.start, self._flight.now()

    # --- the timeline, the replay and the ghost ------------------------------------------

    @_publishing
    def scrub(self, t: float) -> None:
        """Show the flight as it was at time ``t`` (paused); the present at or after it."""
        if not math.isfinite(t):
            raise InvalidInput("t", "must be a finite time in seconds")
        self._playing = False
        self._sim_debt = 0.0
        live = self._flight.now()
        self._timeline.cursor = None if t >= live - 1e-9 else max(float(t), self._timeline.start)

    @_publishing
    def branch(self) -> None:
        """Fly on from the scrubbed time: the vehicle (and the ghost) and the guidance as
        they were then, the scene as it is now; the history after that time is dropped (paused)."""
        self._check_writable()
        frame = self._timeline.shown()
        if frame is None:
            raise InvalidInput("t", "nothing to branch from: scrub the timeline to an earlier time first")
        self._flight.restore(frame.t, frame.flight, self._ghost.flown(frame.scenario),
                             self._ghost.flown(self._flight.scenario))
        self._timeline.drop_after(frame.t)
        self._timeline.cursor = None
        self._playing = False
        self._sim_debt = 0.0
        self._version += 1

    def replay(self, scenario: Scenario, label: str) -> SessionPublic:
        """Replay a stored run read-only: fly ``scenario`` to its end now, show its start.

        Args:
            scenario: The run's scenario (runs are deterministic: the same flight).
            label: The run's id, shown as the replay's name.
        """
        validate(scenario)
        self.warm_up()
        return self._replay(scenario, label)

    @_publishing
    def _replay(self, scenario: Scenario, label: str) -> None:
        self._playing = False
        self._history.clear()
        self._fly_replay(scenario, label)

    def _fly_replay(self, scenario: Scenario, label: str) -> None:
        self._timeline.replay = None
        self._load(scenario)
        while not self._flight.all_done():
            self._advance_period()
        self._timeline.replay = label
        self._timeline.cursor = self._timeline.start

    def set_ghost(self, law: str | None) -> SessionPublic:
        """Fly a ghost: a second vehicle with law ``law`` through the same scene at the same
        time; None removes it. Both start afresh from the start (paused), so that the two
        paths are compared from the same instant; a replay is flown again with it. Removing
        the ghost also starts the vehicle afresh (the flight is flown again without it);
        removing a ghost when none flies changes nothing.

        Raises:
            InvalidInput: ``ghost.law`` is not one of :data:`~quadavoid_app.core.LAWS`.
        """
        Ghost.check(law)
        if law is not None and self.scenario.vehicles:
            raise InvalidInput("ghost.law", "a scene of several vehicles flies without a ghost")
        self.warm_up()  # a replay is flown again at once
        with self._lock:
            if law is None and self._ghost.law is None:
                return self._snapshot()
            return self._fly_ghost(law)

    @_publishing
    def _fly_ghost(self, law: str | None) -> None:
        self._ghost.law = law
        self._playing = False
        if self._timeline.replay is not None:
            self._fly_replay(self._flight.scenario, self._timeline.replay)
        else:
            self._load(self._flight.scenario)

    # --- commands -----------------------------------------------------------------

    def load(self, scenario: Scenario) -> SessionPublic:
        """Replace the scenario and start it afresh (paused); ends a replay."""
        validate(scenario)
        return self._load_afresh(scenario)

    @_publishing
    def _load_afresh(self, scenario: Scenario) -> None:
        self._playing = False
        self._timeline.replay = None
        self._history.clear()
        self._selected = None
        self._load(scenario)

    @_publishing
    def reset(self) -> None:
        """Restart the current scenario, edits included, from its start (paused).

        A replay goes back to its start instead."""
        self._playing = False
        if self._timeline.replay is not None:
            self._timeline.cursor = self._timeline.start
        else:
            self._load(self._flight.scenario)

    @_publishing
    def play(self) -> None:
        """Play: from the present if the timeline was scrubbed; a flight that has ended
        (or a replay at its end) starts again from the start."""
        tl = self._timeline
        if tl.replay is not None:
            if tl.cursor is None:
                tl.cursor = tl.start
        elif tl.cursor is not None:
            tl.cursor = None
        elif self._flight.all_done():
            self._load(self._flight.scenario)
        self._set_playing(True)

    @_publishing
    def pause(self) -> None:
        self._set_playing(False)

    def _set_playing(self, playing: bool) -> None:
        self._playing = playing
        self._sim_debt = 0.0

    def step(self, periods: int = 1) -> SessionPublic:
        """Advance by ``periods`` control periods (pauses first; stops at the outcome)."""
        if not 1 <= periods <= 10_000:
            raise InvalidInput("periods", "must be between 1 and 10000")
        self.warm_up()
        return self._step(periods)

    @_publishing
    def _step(self, periods: int) -> None:
        self._check_writable()
        self._playing = False
        self._timeline.cursor = None
        for _ in range(periods):
            if self._advance_period():
                break

    @_publishing
    def set_time_scale(self, scale: float) -> None:
        """Simulated seconds per wall-clock second, within [0.1, 10]."""
        if not (math.isfinite(scale) and self.MIN_TIME_SCALE <= scale <= self.MAX_TIME_SCALE):
            raise InvalidInput("time_scale", f"must be within [{self.MIN_TIME_SCALE}, {self.MAX_TIME_SCALE}]")
        self._time_scale = float(scale)

    # --- edits --------------------------------------------------------------------

    def _edit(self, new: Scenario, group: str | None = None, field: str = "obstacles") -> None:
        """Apply an edited scenario to the flying vehicle, keeping its state (an undo step).

        Args:
            new: The edited scenario.
            group: Edits of one group (one drag, one slider) in quick succession make one
                undo step.
            field: The field a refusal names.

        Raises:
            InvalidInput: ``new`` breaks a rule of :func:`~quadavoid_app.core.validate`.
            Conflict: It puts an obstacle onto a vehicle where it flies now.
        """
        self._check_writable()
        validate(new, check_start=restarts(self._flight.scenario, new))
        self._flight.check_clear(new, field)
        self._history.record(self._flight.scenario, group)
        self._apply(new)

    def _apply(self, new: Scenario) -> None:
        if restarts(self._flight.scenario, new):
            # a start moved, a vehicle came or went: the flight starts afresh (paused)
            self._playing = False
            self._load(new)
            return
        self._flight.apply(new, self._ghost.flown(new))
        self._timeline.cursor = None  # an edit is made to the present
        self._version += 1

    @_publishing
    def undo(self) -> None:
        """Take back the last edit."""
        self._check_writable()
        self._flight.check_clear(self._history.previous(), "undo")
        self._apply(self._history.undo(self._flight.scenario))

    @_publishing
    def redo(self) -> None:
        """Make the last undone edit again."""
        self._check_writable()
        self._flight.check_clear(self._history.following(), "redo")
        self._apply(self._history.redo(self._flight.scenario))

    @_publishing
    def set_title(self, title: str) -> None:
        """Change the scenario's title."""
        title = str(title).strip()
        if len(title) > 200:
            raise InvalidInput("title", "at most 200 characters")
        self._edit(replace(self._flight.scenario, title=title), group="title")

    @_publishing
    def set_obstacle(self, obstacle_id: str, position: Vec3 | None = None,
                     radius: float | None = None, group: str | None = None) -> None:
        """Move and/or resize an obstacle (``group``: see :meth:`_edit`)."""
        sc = self._flight.scenario
        try:
            old = sc.obstacle(obstacle_id)
        except KeyError:
            raise NotFound("obstacle", obstacle_id) from None
        pos = old.position
        if position is not None:
            # a moving obstacle is dropped where it is now and moves on from there:
            # its position at t = 0 is the drop less the way it has come since
            d = obstacle_displacement(old, self._flight.now()) if old.moving else (0.0, 0.0, 0.0)
            x, y, z = (float(c) - dc for c, dc in zip(position, d, strict=True))
            pos = (x, y, z)
        new = replace(old, position=pos, radius=float(radius) if radius is not None else old.radius)
        self._edit(sc.with_obstacle(new), group, "position" if position is not None else "radius")

    def add_obstacle(self, position: Vec3, radius: float, obstacle_id: str | None = None) -> Obstacle:
        """Add an obstacle; returns it (with its id)."""
        with self._lock:
            sc = self._flight.scenario
            oid = obstacle_id or sc.next_obstacle_id()
            if any(o.id == oid for o in sc.obstacles):
                raise InvalidInput("id", f"obstacle {oid!r} exists already")
            ob = Obstacle(oid, cast(Vec3, tuple(float(c) for c in position)), float(radius))
            self._add(sc.with_obstacle(ob))
            return ob

    @_publishing
    def _add(self, new: Scenario) -> None:
        self._edit(new, field="position")

    @_publishing
    def remove_obstacle(self, obstacle_id: str) -> None:
        try:
            new = self._flight.scenario.without_obstacle(obstacle_id)
        except KeyError:
            raise NotFound("obstacle", obstacle_id) from None
        self._edit(new)

    @_publishing
    def set_target(self, position: Vec3, group: str | None = None, vehicle: str | None = None) -> None:
        """Move the target (of ``vehicle`` in a scene of several; by default the selected one's)."""
        sc = self._flight.scenario
        k = index_of(sc, vehicle if vehicle is not None else self._selected_in(sc))
        self._edit(with_target(sc, k, position), group, "position")

    def _selected_in(self, sc: Scenario) -> str | None:
        return sc.vehicles[self._row(sc)].id if sc.vehicles else None

    @_publishing
    def select_vehicle(self, vehicle: str) -> None:
        """Read out the guidance of ``vehicle`` (a scene of several): its cones, focus, events."""
        sc = self._flight.scenario
        if not sc.vehicles:
            raise InvalidInput("vehicle", "the scene has one vehicle")
        index_of(sc, vehicle)
        self._selected = vehicle

    @_publishing
    def set_vehicle(self, vehicle: str, start: Vec3 | None = None, target: Vec3 | None = None,
                    group: str | None = None) -> None:
        """Move a vehicle's start (the flight starts afresh, paused) and/or its target
        (``group``: see :meth:`_edit`)."""
        sc = self._flight.scenario
        k = index_of(sc, vehicle)
        new = sc
        if target is not None:
            new = with_target(new, k, target)
        if start is not None:
            new = with_start(new, k, start)
        self._edit(new, group, "start" if start is not None else "target")

    @_publishing
    def add_vehicle(self, start: Vec3, target: Vec3, vehicle_id: str | None = None) -> None:
        """Add a vehicle (selected); the flight starts afresh with it (paused)."""
        new, vid = with_vehicle(self._flight.scenario, start, target, vehicle_id)
        if self._ghost.law is not None:
            raise InvalidInput("vehicles", "a scene of several vehicles flies without a ghost: "
                                           "remove the ghost first")
        self._edit(new, field="start")
        self._selected = vid

    @_publishing
    def remove_vehicle(self, vehicle: str) -> None:
        """Remove a vehicle; the flight starts afresh without it (paused)."""
        self._edit(without_vehicle(self._flight.scenario, vehicle), field="vehicle")

    @_publishing
    def set_controller(self, **changes: Any) -> None:
        """Change controller parameters (ControllerParams field names, internal units)."""
        sc = self._flight.scenario
        try:
            controller = replace(sc.controller, **changes)
        except TypeError as exc:
            raise InvalidInput("controller", str(exc)) from None
        group = "controller:" + ",".join(sorted(changes))
        self._edit(replace(sc, controller=controller), group=group)

    # --- running ------------------------------------------------------------------

    def tick(self, wall_dt: float) -> bool:
        """Advance by ``wall_dt`` wall-clock seconds times the time scale, if playing.

        Returns True if the simulation (or a replay's time cursor) moved.
        """
        self.warm_up()
        with self._lock:
            if not self._playing:
                return False
            step = min(wall_dt, 0.25) * self._time_scale
            if self._timeline.replay is not None:
                return self._tick_replay(step)
            sim = self._flight.scenario.sim
            period = sim.dt * sim.control_every
            self._sim_debt += step
            moved = False
            while self._playing and self._sim_debt >= period:
                self._advance_period()
                self._sim_debt -= period
                moved = True
            return moved

    def _tick_replay(self, step: float) -> bool:
        tl = self._timeline
        cursor = (tl.cursor if tl.cursor is not None else tl.start) + step
        if cursor >= self._flight.now() - 1e-9:
            tl.cursor = None
            self._playing = False
        else:
            tl.cursor = cursor
        return True

    def subscribe(self, fn: Callable[[SessionPublic], None]) -> Callable[[], None]:
        """Call ``fn(state)`` at every publish; returns a function that unsubscribes."""
        return self._subscribers.subscribe(fn)

    def _publish_now(self) -> None:
        self._subscribers.publish(self.state())

    def start(self) -> None:
        """Run the real-time loop in a background thread."""
        self._runner.start()

    def stop(self) -> None:
        """Stop the real-time loop and wait for its thread."""
        self._runner.stop()

    def warm_up(self) -> None:
        """Compile the kernel, or load it from numba's cache, outside the session's lock
        (:class:`~.runner.Warmup`); returns at once once done."""
        self._warmup.warm_up()

    def wait_warm(self, timeout: float) -> bool:
        """Wait up to ``timeout`` [s] for the kernel (:meth:`warm_up`), starting its loading in
        a background thread if nothing has yet; True once it is ready."""
        return self._warmup.wait(timeout)
