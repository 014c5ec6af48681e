"""The flight: the fleet the live session flies, and what each of its vehicles has logged.

Row 0 of the fleet is the vehicle, row 1 the ghost if one flies (:mod:`.ghost`); a
scene of several vehicles takes one row each, in the scene's order (:mod:`.vehicles`).
Alone, the vehicle flies on past its outcome (a step after it moves on); with a
ghost, or in a scene of several, each stops at its own, and the flight ends when all
have theirs.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..core import Event, Fleet, FleetState, Scenario, Trajectory, gain_bounds
from ..core.sections import clearance
from ..core.simulate import n_rows, obstacle_displacement
from ..errors import Conflict, InvalidInput
from ..export import Flight as FlightExport
from .samples import SampleLog
from .vehicles import check_live

__all__ = ["Flight", "MAX_HISTORY_SAMPLES"]

MAX_HISTORY_SAMPLES = 100_000
"""Most trajectory samples the live session keeps, whatever the log rate."""
_NAMES = ("the vehicle", "the ghost")
"""Each row of the fleet as a refusal names it."""


class Flight:
    """The fleet flying the scene, its logged samples and events.

    Args:
        max_obstacles: Obstacle slots, room for live additions.
        history: Seconds of samples kept [s].
        max_events: Events kept per vehicle.
    """

    def __init__(self, max_obstacles: int, history: float, max_events: int) -> None:
        self._max_obstacles = max_obstacles
        self._history = history
        self._max_events = max_events
        self.scenario: Scenario
        """The current scene, edits included."""
        self.fleet: Fleet
        self.observed = False
        """The obstacles were observed afresh since the guidance's last update (an edit while
        paused): the readouts of the focus come from that observation."""
        self.warnings: tuple[str, ...] = ()
        """Gain bounds (eqs. 30-32) that the current gains break."""
        self.logs: list[SampleLog] = []
        self.events: list[list[Event]] = []

    def check_size(self, scenario: Scenario) -> None:
        if len(scenario.obstacles) > self._max_obstacles:
            raise InvalidInput("obstacles", f"the live session holds at most {self._max_obstacles}")

    def load(self, scenario: Scenario, flown: Sequence[Scenario]) -> None:
        """Start afresh: ``flown`` is the scenario of each vehicle (the vehicle's, the ghost's)."""
        check_live(scenario)
        self.check_size(scenario)
        self.scenario = scenario
        self.fleet = Fleet(
            flown, halt=len(flown) > 1 or bool(scenario.vehicles), log=True,
            log_capacity=max(4, 2 * scenario.sim.control_every // scenario.sim.log_every + 2),
            event_capacity=64,
            max_obstacles=self._max_obstacles + n_rows(scenario) - len(scenario.obstacles),
        )
        self.fleet.observe()
        self.observed = False
        self.warnings = gain_bounds(scenario.controller, scenario.vehicle).warnings
        rows = max(2, len(self.fleet.scenarios))
        self.logs = [SampleLog(self._max_obstacles) for _ in range(rows)]
        self.events = [[] for _ in range(rows)]

    @property
    def vehicles(self) -> int:
        return len(self.fleet.scenarios)

    def name(self, i: int) -> str:
        """Row i as a refusal names it."""
        vid = self.fleet.scenarios[i].vehicle_id
        return f"vehicle {vid}" if vid else _NAMES[i]

    def now(self) -> float:
        """Simulated time of the flight [s]: of the vehicle still flying, when one has stopped."""
        return max(self.fleet.time(i) for i in range(self.vehicles))

    def all_done(self) -> bool:
        """Every vehicle has its outcome: the flight has ended."""
        return all(self.fleet.outcome(i) is not None for i in range(self.vehicles))

    def advance_period(self) -> None:
        """One control period of every vehicle; what they logged is kept."""
        f = self.fleet
        f.advance(self.scenario.sim.control_every)
        self.observed = False
        limit = max(1, min(MAX_HISTORY_SAMPLES, int(self._history * self.scenario.sim.log_rate)))
        for i in range(self.vehicles):
            traj = f.drain_log(i)
            if len(traj):
                sc = f.scenarios[i]
                self.logs[i].append(traj, limit, sc.controller.law, sc.obstacles)
            events = f.drain_events(i)
            if events:
                kept = self.events[i]
                kept.extend(events)
                del kept[:-self._max_events]

    def view(self) -> FleetState:
        """The state now, to read out at once."""
        return self.fleet.view()

    def save(self) -> FleetState:
        """The state now, kept (a timeline frame)."""
        return self.fleet.save()

    def events_until(self, t: float | None) -> tuple[tuple[Event, ...], ...]:
        """Each vehicle's events (at or before ``t`` [s] if given)."""
        if t is None:
            return tuple(tuple(e) for e in self.events)
        return tuple(tuple(e for e in evs if e.t <= t + 1e-9) for evs in self.events)

    def check_clear(self, new: Scenario, field: str) -> None:
        """Refuse ``new`` if an obstacle it moves, resizes or adds overlaps a vehicle now.

        The vehicle (and the ghost) is where it flies; an obstacle put onto it would be a
        collision made by the edit, not by the guidance, so it is refused like a target
        inside a sphere. Obstacles the edit leaves as they are are not looked at (one the
        vehicle has flown into stays a collision)."""
        before = {o.id: o for o in self.scenario.obstacles}
        t = self.now()
        for ob in new.obstacles:
            if before.get(ob.id) == ob:
                continue
            dx, dy, dz = obstacle_displacement(ob, t) if ob.moving else (0.0, 0.0, 0.0)
            rows = [(code, x + dx, y + dy, z + dz, r, lo + dz, hi + dz)
                    for code, x, y, z, r, lo, hi in ob.rows()]
            for i in range(self.vehicles):
                at = self.fleet.position(i)
                gap = clearance(rows, at, new.vehicle.radius)
                if gap <= 0.0:
                    where = ", ".join(f"{c:.2f}" for c in at)
                    raise Conflict(field, f"would put obstacle {ob.id} onto {self.name(i)} at "
                                          f"({where}) m, {-gap:.2f} m inside its boundary; "
                                          f"keep it clear of {self.name(i)}")

    def apply(self, new: Scenario, flown: Sequence[Scenario]) -> None:
        """Fly on in the edited scene ``new`` (``flown``: each vehicle's scenario of it),
        each vehicle where it is."""
        self.check_size(new)
        if n_rows(new) > self.fleet.OBS.shape[1]:
            raise InvalidInput("obstacles", "the meshes' coverings do not fit the live session: "
                               "load the scenario afresh")
        old_ids = [o.id for o in self.scenario.obstacles]
        new_ids = [o.id for o in new.obstacles]
        self._set_scene(flown)
        self.fleet.observe()
        self.observed = True
        for log in self.logs:
            log.remap(old_ids, new_ids)
        self.scenario = new
        self.warnings = gain_bounds(new.controller, new.vehicle).warnings

    def _set_scene(self, flown: Sequence[Scenario]) -> None:
        for i, sc in enumerate(_rows(flown)):
            self.fleet.set_obstacles(i, sc)
            self.fleet.set_target(i, sc.target)
            self.fleet.set_params(i, sc)

    def restore(self, t: float, saved: FleetState, flown_then: Sequence[Scenario],
                flown_now: Sequence[Scenario]) -> None:
        """Fly on from a saved state of time ``t`` [s] in the scene as it is now: the history
        after ``t`` is dropped."""
        f = self.fleet
        for i, sc in enumerate(_rows(flown_then)):
            f.set_obstacles(i, sc)  # the ids the saved guidance memory refers to
        f.restore(saved)
        self._set_scene(flown_now)
        f.observe()
        # the kernel logs the sample of time t at the start of the step from t: the
        # branch logs it again
        for log in self.logs:
            log.cut(t)
        self.events = [[e for e in evs if e.t <= t + 1e-9] for evs in self.events]

    def trajectory(self, i: int, since: float | None, until: float | None) -> Trajectory:
        f = self.fleet
        vehicle = f.scenarios[i].vehicle_id if i < self.vehicles else ""
        return self.logs[i].trajectory(tuple(o.id for o in self.scenario.obstacles), since, until,
                                       vehicle, f.vehicle_ids(i) if vehicle else ())

    def export(self, i: int, label: str, law: str, since: float | None,
               until: float | None) -> FlightExport:
        """(label, law, trajectory) of vehicle i, as the trajectory export holds it."""
        return (label, self.logs[i].law(law, since, until), self.trajectory(i, since, until))


def _rows(flown: Sequence[Scenario]) -> list[Scenario]:
    """The scenario of each fleet row: a scene of several vehicles takes one row each."""
    return [row for sc in flown for row in sc.flights()]
