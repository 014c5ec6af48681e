"""The live session: one object owns the running simulation; adapters drive it.

:class:`LiveSession` holds the current (edited) scenario, a one-vehicle
:class:`~quadavoid_app.core.Fleet` that flies on past its outcome, play /
pause / time scale, the flown trajectory and the events, behind one lock.
The viewer and the API are two adapters on it: they call its commands and
read :meth:`LiveSession.state`, or subscribe to the states it publishes.
Neither imports the other.

Edits are applied between control periods, so the guidance sees an edit at
its next update, at most one control period later.

A flight ends: at its outcome (arrived, collided, stuck or timeout) the
session pauses, and Play flies again from the start.

The timeline: the session keeps the flown history, bounded, and can show it.
Every 1/:data:`FRAME_RATE` simulated seconds it records a frame (the
vehicle's and the guidance's state arrays and the scenario then), at most
``history * FRAME_RATE`` frames (15 minutes at 10 frames a second by
default): when full, the oldest frame goes. The logged samples are capped
the same way (``history`` seconds, at most :data:`MAX_HISTORY_SAMPLES`).
:meth:`LiveSession.scrub` shows the state at an earlier time (paused); Play
returns to the present; :meth:`LiveSession.branch` flies on from the scrubbed
state (the scene as it is now), dropping the history after it. A stored run
can be replayed read-only (:meth:`LiveSession.replay`): it is flown to its
end at once and Play moves the time cursor through it.

Every edit can be undone and redone (:meth:`LiveSession.undo`,
:meth:`LiveSession.redo`); a drag is one edit.

The ghost (:meth:`LiveSession.set_ghost`): a second vehicle flying another
law through the same scene at the same time, so that the two paths can be
compared. It is the second vehicle of the same fleet: every edit reaches
both, the timeline records both (scrub shows both at the scrubbed time, a
branch flies both on from it, a reset restarts both), and each stops at its
own outcome; the flight ends when both have theirs.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, cast

import numpy as np

from ..core import LAWS, Fleet, Obstacle, Scenario, Trajectory, gain_bounds, validate
from ..core import layout as L
from ..core.sections import clearance
from ..core.simulate import Event, n_rows, obstacle_displacement
from ..core.transforms import euler_to_quat_wxyz
from ..errors import Conflict, InvalidInput, NotFound
from ..export import Flight, FlightLaw
from .schema import (
    GhostPublic,
    Mode,
    ObstacleStateName,
    ObstacleStatePublic,
    OutcomeName,
    SessionPublic,
    ShapeName,
)

__all__ = ["LiveSession", "FRAME_RATE"]

Vec3 = tuple[float, float, float]
MAX_HISTORY_SAMPLES = 100_000
"""Most trajectory samples the live session keeps, whatever the log rate."""
FRAME_RATE = 10.0
"""Timeline frames recorded per simulated second."""
MAX_UNDO = 200
"""Edits that can be undone."""
_GROUP_S = 1.0
"""Edits of one group (a drag, one slider) closer than this in time are one undo step [s]."""
_STATE_ARRAYS = ("X", "CF", "CI", "TGT", "OBS", "OI", "OF")
"""The fleet's per-vehicle arrays that make up the state of a flight (a timeline frame):
row 0 the vehicle, row 1 the ghost if one flies."""
_PER_OBSTACLE = ("OBS", "OI", "OF")


@dataclass(frozen=True)
class _Frame:
    """The state of the flight at one time: enough to draw it and to fly on from it."""

    t: float
    scenario: Scenario
    arrays: dict[str, np.ndarray] = field(repr=False)
    """Copies of the fleet's arrays (_STATE_ARRAYS), one row a vehicle, trimmed to the
    obstacle rows in use."""


class _SampleLog:
    """One vehicle's logged samples and distances to each obstacle, bounded.

    Args:
        width: Obstacle columns of the distances.
    """

    def __init__(self, width: int) -> None:
        self._width = width
        self.samples = np.empty((256, L.N_LG))
        self.dists = np.full((256, width), np.nan)
        self.positions = np.full((256, width, 3), np.nan)
        """Each obstacle's centre at each sample [m] (NaN where it was not in the scene)."""
        self.laws = np.zeros(256, dtype=np.int8)
        """The law each sample was flown under, an index into LAWS."""
        self.moved = False
        """Some obstacle moved while these samples were flown: the export carries positions."""
        self.n = 0

    def append(self, traj: Trajectory, limit: int, law: str, obstacles: Sequence[Obstacle]) -> None:
        """Add drained samples flown under ``law`` among ``obstacles`` (the scene's, in the
        order of the trajectory's columns), keeping at most ``limit`` (the oldest go first)."""
        samples, dists = traj.samples, traj.distances
        k = len(samples)
        n = self.n
        if n + k > limit:
            # drop the oldest quarter at once, so that shifting is rare
            drop = max(n + k - limit, limit // 4)
            drop = min(drop, n)
            for a in (self.samples, self.dists, self.positions, self.laws):
                a[: n - drop] = a[drop:n]
            n -= drop
        if n + k > len(self.samples):
            cap = max(2 * len(self.samples), n + k)
            grown = np.empty((cap, L.N_LG))
            grown[:n] = self.samples[:n]
            self.samples = grown
            grown_d = np.full((cap, self._width), np.nan)
            grown_d[:n] = self.dists[:n]
            self.dists = grown_d
            grown_p = np.full((cap, self._width, 3), np.nan)
            grown_p[:n] = self.positions[:n]
            self.positions = grown_p
            grown_l = np.zeros(cap, dtype=np.int8)
            grown_l[:n] = self.laws[:n]
            self.laws = grown_l
        m = dists.shape[1]
        self.samples[n:n + k] = samples
        self.dists[n:n + k] = np.nan
        self.dists[n:n + k, :m] = dists
        self.positions[n:n + k] = np.nan
        if traj.obstacle_positions is not None:
            self.positions[n:n + k, :m] = traj.obstacle_positions
            self.moved = True
        elif m:  # every obstacle at rest where it stands
            self.positions[n:n + k, :m] = [o.position for o in obstacles[:m]]
        self.laws[n:n + k] = LAWS.index(law)
        self.n = n + k

    def cut(self, t: float) -> None:
        """Drop the samples at and after time ``t`` [s]."""
        n = self.n
        self.n = int(np.searchsorted(self.samples[:n, L.LG_T], t - 1e-9, side="left"))

    def remap(self, old_ids: list[str], new_ids: list[str]) -> None:
        """Keep each obstacle's logged distances in its column when obstacles come and go."""
        if old_ids == new_ids or not self.n:
            return
        n = self.n
        remapped = np.full((n, self._width), np.nan)
        moved = np.full((n, self._width, 3), np.nan)
        for j, oid in enumerate(new_ids):
            if oid in old_ids:
                remapped[:, j] = self.dists[:n, old_ids.index(oid)]
                moved[:, j] = self.positions[:n, old_ids.index(oid)]
        self.dists[:n] = remapped
        self.positions[:n] = moved

    def _span(self, since: float | None, until: float | None) -> tuple[int, int]:
        """The samples [start, end) from ``since`` to ``until`` [s]."""
        n = self.n
        start = 0
        if since is not None and n:
            start = int(np.searchsorted(self.samples[:n, L.LG_T], since, side="left"))
        if until is not None and n:
            n = int(np.searchsorted(self.samples[:n, L.LG_T], until + 1e-9, side="right"))
        return min(start, n), n

    def trajectory(self, ids: tuple[str, ...], since: float | None, until: float | None) -> Trajectory:
        start, n = self._span(since, until)
        positions = self.positions[start:n, :len(ids)].copy() if self.moved else None
        return Trajectory(self.samples[start:n].copy(), self.dists[start:n, :len(ids)].copy(), ids,
                          positions)

    def law(self, now: str, since: float | None, until: float | None) -> FlightLaw:
        """The law of the samples of :meth:`trajectory` for the export: ``now`` (the law
        flown now) when every sample was flown under it, else (``now``, the law of each)."""
        start, n = self._span(since, until)
        rows = self.laws[start:n]
        if (rows == LAWS.index(now)).all():
            return now
        return now, [LAWS[int(i)] for i in rows]


_OUTCOME_NAMES: dict[int, OutcomeName] = {
    L.OUT_ARRIVED: "arrived", L.OUT_COLLIDED: "collided", L.OUT_STUCK: "stuck", L.OUT_TIMEOUT: "timeout"}


def _position_at(ob: Obstacle, t: float) -> Vec3:
    """Where obstacle ``ob`` is at time t [s] (its position for one at rest)."""
    if not ob.moving:
        return ob.position
    d = obstacle_displacement(ob, t)
    return (ob.position[0] + d[0], ob.position[1] + d[1], ob.position[2] + d[2])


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

    def __init__(
        self,
        scenario: Scenario,
        *,
        max_obstacles: int = 32,
        history: float = 900.0,
        max_events: int = 2000,
        publish_rate: float = 60.0,
    ) -> None:
        self._lock = threading.RLock()
        self._subscribers: list[Callable[[SessionPublic], None]] = []
        self._max_obstacles = max_obstacles
        self._history = history
        self._max_events = max_events
        self._publish_period = 1.0 / publish_rate
        self._playing = False
        self._time_scale = 1.0
        self._version = 0
        self._epoch = 0
        self._seq = 0
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._undo: list[tuple[Scenario, str | None, float]] = []
        self._redo: list[Scenario] = []
        self._replay: str | None = None
        self._ghost_law: str | None = None
        self._ready = threading.Event()
        """Set once the kernel is compiled or loaded in this process (:meth:`warm_up`)."""
        self._warm_lock = threading.Lock()
        self._warm_asked = threading.Event()
        self._load(validate(scenario))

    # --- state --------------------------------------------------------------------

    def _load(self, scenario: Scenario) -> None:
        if scenario.vehicles:
            raise InvalidInput("vehicles", "the live session flies one vehicle; fly a scene of "
                               "several headless (quadavoid run, POST /api/runs)")
        if len(scenario.obstacles) > self._max_obstacles:
            raise InvalidInput("obstacles", f"the live session holds at most {self._max_obstacles}")
        self._scenario = scenario
        flown = self._flown(scenario)
        # Alone, the vehicle flies on past its outcome (a step after it moves on); with a
        # ghost each stops at its own, and the flight ends when both have theirs.
        self._fleet = Fleet(
            flown, halt=len(flown) > 1, log=True,
            log_capacity=max(4, 2 * scenario.sim.control_every // scenario.sim.log_every + 2),
            event_capacity=64,
            max_obstacles=self._max_obstacles + n_rows(scenario) - len(scenario.obstacles),
        )
        self._fleet.observe()
        self._observed = False
        self._warnings = gain_bounds(scenario.controller, scenario.vehicle).warnings
        self._log = _SampleLog(self._max_obstacles)
        self._ghost_log = _SampleLog(self._max_obstacles)
        self._events: list[Event] = []
        self._ghost_events: list[Event] = []
        self._sim_debt = 0.0
        self._frames: deque[_Frame] = deque(maxlen=max(2, int(self._history * FRAME_RATE)))
        self._cursor: float | None = None
        self._record_frame()
        self._version += 1
        self._epoch += 1

    def _flown(self, scenario: Scenario) -> list[Scenario]:
        """The scenario of each vehicle: the vehicle's, and the ghost's (its law) if one flies."""
        if self._ghost_law is None:
            return [scenario]
        ghost = replace(scenario, controller=replace(scenario.controller, law=self._ghost_law))
        return [scenario, ghost]

    def _now(self) -> float:
        """Simulated time of the flight [s]: of the vehicle still flying, when one has stopped."""
        f = self._fleet
        return max(f.time(i) for i in range(len(f.scenarios)))

    def _all_done(self) -> bool:
        """Every vehicle has its outcome: the flight has ended."""
        f = self._fleet
        return all(f.outcome(i) is not None for i in range(len(f.scenarios)))

    @property
    def ghost_law(self) -> str | None:
        """The law the ghost flies; None without a ghost."""
        with self._lock:
            return self._ghost_law

    @property
    def scenario(self) -> Scenario:
        """The current scenario, edits included."""
        with self._lock:
            return self._scenario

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
        if self._cursor is not None:
            frame = self._frame_at(self._cursor)

            def until(events: list[Event]) -> tuple[Event, ...]:
                return tuple(e for e in events if e.t <= frame.t + 1e-9)

            return self._build_state(frame.scenario, frame.arrays, frame.t, until(self._events),
                                     until(self._ghost_events), observed=False)
        f = self._fleet
        arrays = {name: getattr(f, name) for name in _STATE_ARRAYS}
        return self._build_state(self._scenario, arrays, self._now(), tuple(self._events),
                                 tuple(self._ghost_events), observed=self._observed)

    def _build_state(self, sc: Scenario, a: dict[str, np.ndarray], t: float, events: tuple[Event, ...],
                     ghost_events: tuple[Event, ...], observed: bool) -> SessionPublic:
        """The state from the fleet's arrays ``a`` (row 0 the vehicle, row 1 the ghost) at time t."""
        x, cf, ci, of_, oi, tgt = a["X"][0], a["CF"][0], a["CI"][0], a["OF"][0], a["OI"][0], a["TGT"][0]
        ids = [o.id for o in sc.obstacles]
        obstacles: list[ObstacleStatePublic] = []
        owner: list[int] = []  # kernel row -> obstacle (a mesh has one row per covering column)
        row_xy: list[tuple[float, float]] = []
        for k, ob in enumerate(sc.obstacles):
            ob_rows = ob.rows()
            owner += [k] * len(ob_rows)
            # a moving obstacle's section circles are where it is at t, every row alike
            dx, dy, _ = obstacle_displacement(ob, t) if ob.moving else (0.0, 0.0, 0.0)
            row_xy += [(r[1] + dx, r[2] + dy) for r in ob_rows]
        for k, ob in enumerate(sc.obstacles):
            rows = [r for r, o in enumerate(owner) if o == k]
            # a mesh shows its nearest column's geometry, and all its section circles
            j = min(rows, key=lambda r: of_[r, L.OF_D3] - of_[r, L.OF_RB])
            of = of_[j]
            obstacles.append(ObstacleStatePublic(
                id=ob.id, position=_position_at(ob, t), radius=ob.radius,
                boundary_radius=sc.vehicle.radius + ob.radius,
                distance=float(of[L.OF_DT]), bearing=float(of[L.OF_PSI_MO]),
                alpha=float(of[L.OF_ALPHA]), beta=float(of[L.OF_BETA]),
                state=cast(ObstacleStateName, L.OBSTACLE_STATE_NAMES[int(oi[j, L.OI_STATE])]),
                group=int(oi[j, L.OI_GROUP]),
                colliding=bool(of[L.OF_D3] < of[L.OF_RB]),
                shape=cast(ShapeName, ob.shape),
                sections=tuple((float(row_xy[r][0]), float(row_xy[r][1]), float(of_[r, L.OF_R]))
                               for r in rows if of_[r, L.OF_R] > 0.0),
            ))
        track = int(ci[L.CI_TRACK])
        mode = int(ci[L.CI_MODE])
        track = owner[track] if 0 <= track < len(owner) else -1
        tracked = ids[track] if 0 <= track < len(ids) and mode in (L.MODE_AVOID, L.MODE_COAST) else None
        focus_row = int(ci[L.CI_FOCUS])
        focus = owner[focus_row] if 0 <= focus_row < len(owner) else -1
        outcome = _OUTCOME_NAMES.get(int(ci[L.CI_OUTCOME]))
        roll, pitch, yaw = float(x[L.X_PHI]), float(x[L.X_THETA]), float(x[L.X_PSI])
        alpha, beta, e = float(cf[L.CF_ALPHA]), float(cf[L.CF_BETA]), float(cf[L.CF_E])
        distance = float(cf[L.CF_FOCUS_DT])
        if observed and 0 <= focus < len(ids):
            # An edit while paused: the geometry of the focus is fresh (observed where the
            # vehicle stands), the guidance's own numbers are from before the edit.
            of = of_[focus_row]
            distance, alpha = float(of[L.OF_DT]), float(of[L.OF_ALPHA])
            alone = sum(1 for o in obstacles if o.group == obstacles[focus].group) <= 1
            if alone and math.isfinite(beta):
                beta = math.copysign(float(of[L.OF_BETA]), beta)
            if math.isfinite(e):
                e = beta - alpha
        self._seq += 1
        frames = self._frames
        return SessionPublic(
            scenario=sc.name, version=self._version, epoch=self._epoch, seq=self._seq,
            t=t, playing=self._playing,
            time_scale=self._time_scale, mode=cast(Mode, L.MODE_NAMES[mode]),
            outcome=outcome,
            position=(float(x[L.X_X]), float(x[L.X_Y]), float(x[L.X_Z])),
            velocity=(float(x[L.X_VX]), float(x[L.X_VY]), float(x[L.X_VZ])),
            euler=(roll, pitch, yaw),
            quat_wxyz=tuple(float(q) for q in euler_to_quat_wxyz(roll, pitch, yaw)),  # type: ignore[arg-type]
            speed=float(math.hypot(x[L.X_VX], x[L.X_VY])), yaw_rate=float(x[L.X_DPSI]),
            heading=float(cf[L.CF_PSI_M]), omega_cmd=float(cf[L.CF_OMEGA]),
            speed_cmd=float(cf[L.CF_SPEED_CMD]), tracked=tracked,
            side={1: "left", -1: "right"}.get(int(ci[L.CI_SIDE])) if tracked else None,
            focus=ids[focus] if 0 <= focus < len(ids) else None,
            alpha=alpha, beta=beta, e=e,
            distance=distance, clearance=float(cf[L.CF_CLEAR]),
            min_clearance=float(cf[L.CF_MIN_CLEAR]), start=sc.start,
            target=tuple(float(c) for c in tgt),  # type: ignore[arg-type]
            d_detect=sc.controller.d_detect, d_active=sc.controller.d_active,
            obstacles=tuple(obstacles), events=events,
            rotor_speeds=(float(cf[L.CF_W1]), float(cf[L.CF_W2]), float(cf[L.CF_W3]),
                          float(cf[L.CF_W4])),
            warnings=self._warnings, title=sc.title,
            cursor=self._cursor, live_t=self._now(),
            history_start=frames[0].t if frames else 0.0, replay=self._replay,
            can_undo=bool(self._undo) and self._replay is None,
            can_redo=bool(self._redo) and self._replay is None,
            law=sc.controller.law, end_t=float(cf[L.CF_END_T]) if outcome is not None else None,
            ghost=self._ghost_view(a, ghost_events) if len(a["X"]) > 1 and self._ghost_law else None,
            ended=all(int(c[L.CI_OUTCOME]) != L.OUT_NONE for c in a["CI"][:len(self._fleet.scenarios)]),
            warming=not self._ready.is_set(),
        )

    def _ghost_view(self, a: dict[str, np.ndarray], events: tuple[Event, ...]) -> GhostPublic:
        assert self._ghost_law is not None
        x, cf, ci = a["X"][1], a["CF"][1], a["CI"][1]
        roll, pitch, yaw = float(x[L.X_PHI]), float(x[L.X_THETA]), float(x[L.X_PSI])
        outcome = _OUTCOME_NAMES.get(int(ci[L.CI_OUTCOME]))
        return GhostPublic(
            law=self._ghost_law,
            position=(float(x[L.X_X]), float(x[L.X_Y]), float(x[L.X_Z])),
            velocity=(float(x[L.X_VX]), float(x[L.X_VY]), float(x[L.X_VZ])),
            quat_wxyz=tuple(float(q) for q in euler_to_quat_wxyz(roll, pitch, yaw)),  # type: ignore[arg-type]
            mode=cast(Mode, L.MODE_NAMES[int(ci[L.CI_MODE])]), outcome=outcome,
            end_t=float(cf[L.CF_END_T]) if outcome is not None else None,
            speed=float(math.hypot(x[L.X_VX], x[L.X_VY])), yaw_rate=float(x[L.X_DPSI]),
            clearance=float(cf[L.CF_CLEAR]), min_clearance=float(cf[L.CF_MIN_CLEAR]),
            events=events,
        )

    def trajectory(self, since: float | None = None, until: float | None = None) -> Trajectory:
        """The flown trajectory since the last load or reset (bounded by ``history``).

        Args:
            since: Only the samples at or after this simulated time [s].
            until: Only the samples at or before this simulated time [s].
        """
        with self._lock:
            return self._log.trajectory(tuple(o.id for o in self._scenario.obstacles), since, until)


    def ghost_trajectory(self, since: float | None = None, until: float | None = None) -> Trajectory:
        """The ghost's flown trajectory, as :meth:`trajectory` (empty without a ghost)."""
        with self._lock:
            return self._ghost_log.trajectory(tuple(o.id for o in self._scenario.obstacles), since, until)

    def flights(self, since: float | None = None, until: float | None = None) -> list[Flight]:
        """What the trajectory export holds: (label, law, trajectory) of the vehicle, and of
        the ghost when one flies, the trajectories as :meth:`trajectory` gives them."""
        with self._lock:
            ids = tuple(o.id for o in self._scenario.obstacles)
            out: list[Flight] = [("vehicle", self._log.law(self._scenario.controller.law, since, until),
                                  self._log.trajectory(ids, since, until))]
            if self._ghost_law is not None:
                out.append(("ghost", self._ghost_log.law(self._ghost_law, since, until),
                            self._ghost_log.trajectory(ids, since, until)))
            return out

    def flights_with_scenario(self) -> tuple[list[Flight], Scenario]:
        """:meth:`flights` and the scenario they were flown in, read together (a load in
        between would pair one scenario's samples with another's name and rate)."""
        with self._lock:
            return self.flights(), self._scenario

    def _sample_limit(self) -> int:
        return max(1, min(MAX_HISTORY_SAMPLES, int(self._history * self._scenario.sim.log_rate)))

    # --- the timeline -------------------------------------------------------------

    def _record_frame(self) -> None:
        f = self._fleet
        m = n_rows(self._scenario)  # a mesh takes a kernel row per covering column
        arrays = {}
        for name in _STATE_ARRAYS:
            rows = getattr(f, name)
            arrays[name] = (rows[:, :m] if name in _PER_OBSTACLE else rows).copy()
        self._frames.append(_Frame(self._now(), self._scenario, arrays))

    def _frame_at(self, t: float) -> _Frame:
        """The latest frame at or before ``t`` (the first one if ``t`` is earlier)."""
        frames = self._frames
        lo, hi = 0, len(frames) - 1
        if t <= frames[0].t:
            return frames[0]
        while lo < hi:  # binary search on the (sorted) frame times
            mid = (lo + hi + 1) // 2
            if frames[mid].t <= t + 1e-9:
                lo = mid
            else:
                hi = mid - 1
        return frames[lo]

    def timeline(self) -> tuple[float, float]:
        """(earliest, latest) simulated time the timeline holds [s]."""
        with self._lock:
            return self._frames[0].t, self._now()

    def scrub(self, t: float) -> SessionPublic:
        """Show the flight as it was at time ``t`` (paused); the present at or after it."""
        if not math.isfinite(t):
            raise InvalidInput("t", "must be a finite time in seconds")
        with self._lock:
            self._playing = False
            self._sim_debt = 0.0
            live = self._now()
            self._cursor = None if t >= live - 1e-9 else max(float(t), self._frames[0].t)
            state = self._snapshot()
        self._publish(state)
        return state

    def branch(self) -> SessionPublic:
        """Fly on from the scrubbed time: the vehicle (and the ghost) and the guidance as
        they were then, the scene as it is now; the history after that time is dropped (paused)."""
        with self._lock:
            self._check_writable()
            if self._cursor is None:
                raise InvalidInput("t", "nothing to branch from: scrub the timeline to an earlier time first")
            frame = self._frame_at(self._cursor)
            f = self._fleet
            for i, sc in enumerate(self._flown(frame.scenario)):
                f.set_obstacles(i, sc)  # the ids the frame's guidance memory refers to
            for name in _STATE_ARRAYS:
                rows = getattr(f, name)
                saved = frame.arrays[name]
                if name in _PER_OBSTACLE:
                    rows[:] = 0
                    rows[:, :saved.shape[1]] = saved
                else:
                    rows[:] = saved
            f.CI[:, L.CI_NEV] = 0
            f.CI[:, L.CI_NLOG] = 0
            for i, sc in enumerate(self._flown(self._scenario)):
                f.set_obstacles(i, sc)
                f.set_target(i, sc.target)
                f.set_params(i, sc)
            f.observe()
            while len(self._frames) > 1 and self._frames[-1].t > frame.t + 1e-9:
                self._frames.pop()
            # the kernel logs the sample of time t at the start of the step from t: the
            # branch logs it again
            self._log.cut(frame.t)
            self._ghost_log.cut(frame.t)
            self._events = [e for e in self._events if e.t <= frame.t + 1e-9]
            self._ghost_events = [e for e in self._ghost_events if e.t <= frame.t + 1e-9]
            self._cursor = None
            self._playing = False
            self._sim_debt = 0.0
            self._version += 1
            state = self._snapshot()
        self._publish(state)
        return state

    def replay(self, scenario: Scenario, label: str) -> SessionPublic:
        """Replay a stored run read-only: fly ``scenario`` to its end now, show its start.

        Args:
            scenario: The run's scenario (runs are deterministic: the same flight).
            label: The run's id, shown as the replay's name.
        """
        validate(scenario)
        self.warm_up()
        with self._lock:
            self._playing = False
            self._undo.clear()
            self._redo.clear()
            self._fly_replay(scenario, label)
            state = self._snapshot()
        self._publish(state)
        return state

    def _fly_replay(self, scenario: Scenario, label: str) -> None:
        self._replay = None
        self._load(scenario)
        while not self._all_done():
            self._advance_period()
        self._replay = label
        self._cursor = self._frames[0].t

    def set_ghost(self, law: str | None) -> SessionPublic:
        """Fly a ghost: a second vehicle with law ``law`` through the same scene at the same
        time; None removes it. Both start afresh from the start (paused), so that the two
        paths are compared from the same instant; a replay is flown again with it. Removing
        the ghost also starts the vehicle afresh (the flight is flown again without it);
        removing a ghost when none flies changes nothing.

        Raises:
            InvalidInput: ``ghost.law`` is not one of :data:`~quadavoid_app.core.LAWS`.
        """
        if law is not None and (not isinstance(law, str) or law not in LAWS):
            raise InvalidInput("ghost.law", f"must be one of {', '.join(LAWS)}, or null for no ghost "
                                            f"(got {law!r})")
        self.warm_up()  # a replay is flown again at once
        with self._lock:
            if law is None and self._ghost_law is None:
                return self._snapshot()
            self._ghost_law = law
            self._playing = False
            if self._replay is not None:
                self._fly_replay(self._scenario, self._replay)
            else:
                self._load(self._scenario)
            state = self._snapshot()
        self._publish(state)
        return state

    # --- commands -----------------------------------------------------------------

    def _check_writable(self) -> None:
        if self._replay is not None:
            raise InvalidInput("session", f"the replay of run {self._replay} is read-only: "
                                          "load a scenario to edit")

    def load(self, scenario: Scenario) -> SessionPublic:
        """Replace the scenario and start it afresh (paused); ends a replay."""
        validate(scenario)
        with self._lock:
            self._playing = False
            self._replay = None
            self._undo.clear()
            self._redo.clear()
            self._load(scenario)
            state = self._snapshot()
        self._publish(state)
        return state

    def reset(self) -> SessionPublic:
        """Restart the current scenario, edits included, from its start (paused).

        A replay goes back to its start instead."""
        with self._lock:
            self._playing = False
            if self._replay is not None:
                self._cursor = self._frames[0].t
            else:
                self._load(self._scenario)
            state = self._snapshot()
        self._publish(state)
        return state

    def play(self) -> SessionPublic:
        """Play: from the present if the timeline was scrubbed; a flight that has ended
        (or a replay at its end) starts again from the start."""
        with self._lock:
            if self._replay is not None:
                if self._cursor is None:
                    self._cursor = self._frames[0].t
            elif self._cursor is not None:
                self._cursor = None
            elif self._all_done():
                self._load(self._scenario)
            return self._set_playing(True)

    def pause(self) -> SessionPublic:
        return self._set_playing(False)

    def _set_playing(self, playing: bool) -> SessionPublic:
        with self._lock:
            self._playing = playing
            self._sim_debt = 0.0
            state = self._snapshot()
        self._publish(state)
        return state

    def step(self, periods: int = 1) -> SessionPublic:
        """Advance by ``periods`` control periods (pauses first; stops at the outcome)."""
        if not 1 <= periods <= 10_000:
            raise InvalidInput("periods", "must be between 1 and 10000")
        self.warm_up()
        with self._lock:
            self._check_writable()
            self._playing = False
            self._cursor = None
            for _ in range(periods):
                if self._advance_period():
                    break
            state = self._snapshot()
        self._publish(state)
        return state

    def set_time_scale(self, scale: float) -> SessionPublic:
        """Simulated seconds per wall-clock second, within [0.1, 10]."""
        if not (math.isfinite(scale) and self.MIN_TIME_SCALE <= scale <= self.MAX_TIME_SCALE):
            raise InvalidInput("time_scale", f"must be within [{self.MIN_TIME_SCALE}, {self.MAX_TIME_SCALE}]")
        with self._lock:
            self._time_scale = float(scale)
            state = self._snapshot()
        self._publish(state)
        return state

    def _edit(self, new: Scenario, group: str | None = None, field: str = "obstacles") -> SessionPublic:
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
        validate(new, check_start=False)
        with self._lock:
            self._check_clear_of_vehicles(new, field)
            now = time.monotonic()
            last = self._undo[-1] if self._undo else None
            if group is None or last is None or last[1] != group or now - last[2] > _GROUP_S:
                self._undo.append((self._scenario, group, now))
                del self._undo[:-MAX_UNDO]
            else:
                self._undo[-1] = (last[0], group, now)
            self._redo.clear()
            return self._apply(new)

    def _check_clear_of_vehicles(self, new: Scenario, field: str) -> None:
        """Refuse ``new`` if an obstacle it moves, resizes or adds overlaps a vehicle now.

        The vehicle (and the ghost) is where it flies; an obstacle put onto it would be a
        collision made by the edit, not by the guidance, so it is refused like a target
        inside a sphere. Obstacles the edit leaves as they are are not looked at (one the
        vehicle has flown into stays a collision)."""
        with self._lock:
            before = {o.id: o for o in self._scenario.obstacles}
            t = self._now()
            f = self._fleet
            names = ("the vehicle", "the ghost")
            for ob in new.obstacles:
                if before.get(ob.id) == ob:
                    continue
                dx, dy, dz = obstacle_displacement(ob, t) if ob.moving else (0.0, 0.0, 0.0)
                rows = [(code, x + dx, y + dy, z + dz, r, lo + dz, hi + dz)
                        for code, x, y, z, r, lo, hi in ob.rows()]
                for i in range(len(f.scenarios)):
                    at = (float(f.X[i, L.X_X]), float(f.X[i, L.X_Y]), float(f.X[i, L.X_Z]))
                    gap = clearance(rows, at, new.vehicle.radius)
                    if gap <= 0.0:
                        where = ", ".join(f"{c:.2f}" for c in at)
                        raise Conflict(field, f"would put obstacle {ob.id} onto {names[i]} at "
                                              f"({where}) m, {-gap:.2f} m inside its boundary; "
                                              f"keep it clear of {names[i]}")

    def _apply(self, new: Scenario) -> SessionPublic:
        with self._lock:
            if len(new.obstacles) > self._max_obstacles:
                raise InvalidInput("obstacles", f"the live session holds at most {self._max_obstacles}")
            if n_rows(new) > self._fleet.OBS.shape[1]:
                raise InvalidInput("obstacles", "the meshes' coverings do not fit the live session: "
                                   "load the scenario afresh")
            self._cursor = None  # an edit is made to the present
            old_ids = [o.id for o in self._scenario.obstacles]
            new_ids = [o.id for o in new.obstacles]
            for i, sc in enumerate(self._flown(new)):
                self._fleet.set_obstacles(i, sc)
                self._fleet.set_target(i, sc.target)
                self._fleet.set_params(i, sc)
            self._fleet.observe()
            self._observed = True
            self._log.remap(old_ids, new_ids)
            self._ghost_log.remap(old_ids, new_ids)
            self._scenario = new
            self._warnings = gain_bounds(new.controller, new.vehicle).warnings
            self._version += 1
            state = self._snapshot()
        self._publish(state)
        return state

    def undo(self) -> SessionPublic:
        """Take back the last edit."""
        with self._lock:
            self._check_writable()
            if not self._undo:
                raise InvalidInput("undo", "nothing to undo")
            self._check_clear_of_vehicles(self._undo[-1][0], "undo")
            previous = self._undo.pop()[0]
            self._redo.append(self._scenario)
            return self._apply(previous)

    def redo(self) -> SessionPublic:
        """Make the last undone edit again."""
        with self._lock:
            self._check_writable()
            if not self._redo:
                raise InvalidInput("redo", "nothing to redo")
            self._check_clear_of_vehicles(self._redo[-1], "redo")
            self._undo.append((self._scenario, None, time.monotonic()))
            return self._apply(self._redo.pop())

    def set_title(self, title: str) -> SessionPublic:
        """Change the scenario's title."""
        title = str(title).strip()
        if len(title) > 200:
            raise InvalidInput("title", "at most 200 characters")
        with self._lock:
            return self._edit(replace(self._scenario, title=title), group="title")

    def set_obstacle(self, obstacle_id: str, position: Vec3 | None = None,
                     radius: float | None = None, group: str | None = None) -> SessionPublic:
        """Move and/or resize an obstacle (``group``: see :meth:`_edit`)."""
        with self._lock:
            sc = self._scenario
            try:
                old = sc.obstacle(obstacle_id)
            except KeyError:
                raise NotFound("obstacle", obstacle_id) from None
            pos = old.position
            if position is not None:
                # a moving obstacle is dropped where it is now and moves on from there:
                # its position at t = 0 is the drop less the way it has come since
                d = obstacle_displacement(old, self._now()) if old.moving else (0.0, 0.0, 0.0)
                pos = tuple(float(c) - dc for c, dc in zip(position, d, strict=True))  # type: ignore[assignment]
            new = replace(old, position=pos,
                          radius=float(radius) if radius is not None else old.radius)
            return self._edit(sc.with_obstacle(new), group, "position" if position is not None else "radius")

    def add_obstacle(self, position: Vec3, radius: float, obstacle_id: str | None = None) -> Obstacle:
        """Add an obstacle; returns it (with its id)."""
        with self._lock:
            sc = self._scenario
            oid = obstacle_id or sc.next_obstacle_id()
            if any(o.id == oid for o in sc.obstacles):
                raise InvalidInput("id", f"obstacle {oid!r} exists already")
            ob = Obstacle(oid, tuple(float(c) for c in position), float(radius))  # type: ignore[arg-type]
            self._edit(sc.with_obstacle(ob), field="position")
            return ob

    def remove_obstacle(self, obstacle_id: str) -> SessionPublic:
        with self._lock:
            try:
                new = self._scenario.without_obstacle(obstacle_id)
            except KeyError:
                raise NotFound("obstacle", obstacle_id) from None
            return self._edit(new)

    def set_target(self, position: Vec3, group: str | None = None) -> SessionPublic:
        with self._lock:
            return self._edit(self._scenario.with_target(position), group)

    def set_controller(self, **changes: Any) -> SessionPublic:
        """Change controller parameters (ControllerParams field names, internal units)."""
        with self._lock:
            sc = self._scenario
            try:
                controller = replace(sc.controller, **changes)
            except TypeError as exc:
                raise InvalidInput("controller", str(exc)) from None
            group = "controller:" + ",".join(sorted(changes))
            return self._edit(replace(sc, controller=controller), group=group)

    # --- running ------------------------------------------------------------------

    def _advance_period(self) -> bool:
        """One control period; returns True if the flight ended in it (and pauses)."""
        f = self._fleet
        before = self._all_done()
        f.advance(self._scenario.sim.control_every)
        self._observed = False
        limit = self._sample_limit()
        vehicles = ((self._log, self._events), (self._ghost_log, self._ghost_events))
        for i in range(len(f.scenarios)):
            log, kept = vehicles[i]
            traj = f.drain_log(i)
            if len(traj):
                sc = f.scenarios[i]
                log.append(traj, limit, sc.controller.law, sc.obstacles)
            events = f.drain_events(i)
            if events:
                kept.extend(events)
                del kept[:-self._max_events]
        t = self._now()
        ended = not before and self._all_done()
        if ended or t >= self._frames[-1].t + 1.0 / FRAME_RATE - 1e-9:
            self._record_frame()
        if ended:
            self._playing = False
        return ended

    def tick(self, wall_dt: float) -> bool:
        """Advance by ``wall_dt`` wall-clock seconds times the time scale, if playing.

        Returns True if the simulation (or a replay's time cursor) moved.
        """
        self.warm_up()
        with self._lock:
            if not self._playing:
                return False
            step = min(wall_dt, 0.25) * self._time_scale
            if self._replay is not None:
                return self._tick_replay(step)
            period = self._scenario.sim.dt * self._scenario.sim.control_every
            self._sim_debt += step
            moved = False
            while self._playing and self._sim_debt >= period:
                self._advance_period()
                self._sim_debt -= period
                moved = True
            return moved

    def _tick_replay(self, step: float) -> bool:
        cursor = (self._cursor if self._cursor is not None else self._frames[0].t) + step
        if cursor >= self._now() - 1e-9:
            self._cursor = None
            self._playing = False
        else:
            self._cursor = cursor
        return True

    def subscribe(self, fn: Callable[[SessionPublic], None]) -> Callable[[], None]:
        """Call ``fn(state)`` at every publish; returns a function that unsubscribes."""
        with self._lock:
            self._subscribers.append(fn)

        def unsubscribe() -> None:
            with self._lock:
                if fn in self._subscribers:
                    self._subscribers.remove(fn)

        return unsubscribe

    def _publish(self, state: SessionPublic) -> None:
        with self._lock:
            subscribers = list(self._subscribers)
        for fn in subscribers:
            try:
                fn(state)
            except Exception:  # a faulty subscriber must not stop the simulation
                import logging

                logging.getLogger(__name__).exception("session subscriber failed")

    def start(self) -> None:
        """Run the real-time loop in a background thread."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="quadavoid-sim", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the real-time loop and wait for its thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def warm_up(self) -> None:
        """Compile the kernel, or load it from numba's cache, outside the session's lock.

        The first advance of a fleet compiles its kernel: with a cold cache minutes on a loaded
        machine (198 s measured), and done by the first flight under the session's lock, every
        session call (the API's, the viewer's) waited for it. A throwaway fleet of the same
        array types is advanced instead, by :meth:`start`'s thread at once, or by the first
        caller that needs it (a step, a tick, a replay); the others wait for it here, outside
        the lock, and meanwhile the state says ``warming``. Returns at once once done.
        """
        if self._ready.is_set():
            return
        with self._warm_lock:
            if self._ready.is_set():
                return
            with self._lock:
                sc = self._scenario
            Fleet([sc], halt=False, log=True, event_capacity=64).advance(1)
            self._ready.set()
        with self._lock:
            state = self._snapshot()
        self._publish(state)  # no longer warming

    def wait_warm(self, timeout: float) -> bool:
        """Wait up to ``timeout`` [s] for the kernel (:meth:`warm_up`), starting its loading in
        a background thread if nothing has yet; True once it is ready. For callers that must
        answer at once rather than wait out a compile (a minute or more with a cold cache)."""
        if self._ready.is_set():
            return True
        if not self._warm_asked.is_set():  # a race starts a second thread at worst: it waits, returns
            self._warm_asked.set()
            threading.Thread(target=self.warm_up, name="quadavoid-warm-up", daemon=True).start()
        return self._ready.wait(timeout)

    def _run(self) -> None:
        self.warm_up()
        last = time.perf_counter()
        next_pub = 0.0
        period = self._publish_period
        while not self._stop.is_set():
            now = time.perf_counter()
            was_playing = self._playing
            moved = self.tick(now - last)
            last = now
            # publish at most publish_rate times a second, and always the state a flight ended in
            if moved and (now >= next_pub or (was_playing and not self._playing)):
                # on a fixed grid of times, so that a loop woken late (a busy machine) still
                # publishes publish_rate times a second: counted from the late wake-up, it lost
                # a quarter of them
                next_pub = next_pub + period if now - next_pub < period else now + period
                self._publish(self.state())
            self._stop.wait(0.004)
