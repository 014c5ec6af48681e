"""The vehicles of the live scene: which one is selected, and the edits of their starts,
targets and number.

A scene of several vehicles (``Scenario.vehicles``) flies in the live session as it
does headless (core/swarm.py): every vehicle sees the others. The state's readouts of
the guidance (the focus, the cones) are those of the *selected* vehicle; every
vehicle's pose and outcome is listed beside them.

A target moved is flown to from where each vehicle is, like an obstacle moved. A start
is where a flight begins: moving one, adding or removing a vehicle starts the flight
afresh from the start (paused). A scene of one vehicle that gains a second becomes a
scene of two (the first keeps its start and target, with the id ``V1``); a scene left
with one vehicle is a scene of one again.
"""

from __future__ import annotations

from dataclasses import replace

from ..core import Scenario, SwarmVehicle
from ..core.swarm import GRID_FROM
from ..errors import InvalidInput, NotFound

__all__ = ["MAX_LIVE_VEHICLES", "index_of", "restarts", "with_target", "with_start",
           "with_vehicle", "without_vehicle", "next_vehicle_id", "check_live"]

Vec3 = tuple[float, float, float]

MAX_LIVE_VEHICLES = GRID_FROM
"""Most vehicles the live session flies in one scene: up to this many, every vehicle has a
slot for each other (all pairs), which the timeline saves and a branch restores as it is."""


def check_live(sc: Scenario) -> None:
    """Refuse a scene of more vehicles than the live session flies."""
    if len(sc.vehicles) > MAX_LIVE_VEHICLES:
        raise InvalidInput("vehicles", f"the live session flies at most {MAX_LIVE_VEHICLES} vehicles "
                                       f"in one scene (got {len(sc.vehicles)}); fly a larger one "
                                       "headless (quadavoid run, POST /api/runs)")


def index_of(sc: Scenario, vehicle_id: str | None) -> int:
    """The fleet row of vehicle ``vehicle_id`` (None: the first; a scene of one: 0).

    Raises:
        NotFound: no vehicle of that id in the scene.
    """
    if vehicle_id is None:
        return 0
    for k, v in enumerate(sc.vehicles):
        if v.id == vehicle_id:
            return k
    if not sc.vehicles and vehicle_id == "":
        return 0
    raise NotFound("vehicle", vehicle_id)


def _point(position: Vec3) -> Vec3:
    x, y, z = (float(c) for c in position)
    return (x, y, z)


def _as_scene(sc: Scenario) -> tuple[SwarmVehicle, ...]:
    """The scene's vehicles; a scene of one as one vehicle ``V1``."""
    if sc.vehicles:
        return sc.vehicles
    return (SwarmVehicle("V1", sc.start, sc.target, None, sc.start_speed, sc.start_heading),)


def _with(sc: Scenario, vehicles: tuple[SwarmVehicle, ...]) -> Scenario:
    """``sc`` flying ``vehicles``: its start and target the first one's (as a scene's are);
    one vehicle left is a scene of one."""
    first = vehicles[0]
    if len(vehicles) == 1:
        return replace(sc, vehicles=(), start=first.start, target=first.target,
                       start_speed=first.start_speed, start_heading=first.start_heading,
                       controller=first.controller or sc.controller)
    return replace(sc, vehicles=vehicles, start=first.start, target=first.target)


def with_target(sc: Scenario, k: int, position: Vec3) -> Scenario:
    """Vehicle k's target moved."""
    if not sc.vehicles:
        return sc.with_target(position)
    vs = list(sc.vehicles)
    vs[k] = replace(vs[k], target=_point(position))
    return _with(sc, tuple(vs))


def with_start(sc: Scenario, k: int, position: Vec3) -> Scenario:
    """Vehicle k's start moved."""
    if not sc.vehicles:
        return replace(sc, start=_point(position))
    vs = list(sc.vehicles)
    vs[k] = replace(vs[k], start=_point(position))
    return _with(sc, tuple(vs))


def next_vehicle_id(sc: Scenario) -> str:
    """A fresh id of the form ``V<n>``."""
    vs = _as_scene(sc)
    taken = {v.id for v in vs}
    n = len(vs) + 1
    while f"V{n}" in taken:
        n += 1
    return f"V{n}"


def with_vehicle(sc: Scenario, start: Vec3, target: Vec3, vehicle_id: str | None) -> tuple[Scenario, str]:
    """``sc`` with one more vehicle (heading for its target at the scene's start speed);
    returns the scene and the vehicle's id."""
    vs = _as_scene(sc)
    vid = vehicle_id or next_vehicle_id(sc)
    if any(v.id == vid for v in vs):
        raise InvalidInput("id", f"vehicle {vid!r} exists already")
    if len(vs) + 1 > MAX_LIVE_VEHICLES:
        raise InvalidInput("vehicles", f"the live session flies at most {MAX_LIVE_VEHICLES} vehicles")
    new = SwarmVehicle(vid, _point(start), _point(target), None, sc.start_speed, None)
    return _with(sc, vs + (new,)), vid


def without_vehicle(sc: Scenario, vehicle_id: str) -> Scenario:
    """``sc`` without vehicle ``vehicle_id`` (a scene keeps one at least)."""
    k = index_of(sc, vehicle_id)
    if not sc.vehicles:
        raise InvalidInput("vehicle", "the scene's only vehicle cannot be removed")
    return _with(sc, sc.vehicles[:k] + sc.vehicles[k + 1:])


def restarts(before: Scenario, after: Scenario) -> bool:
    """The edit from ``before`` to ``after`` starts the flight afresh: vehicles came or
    went, or a start moved (a target moved is flown to from where each vehicle is)."""
    a, b = _as_scene(before), _as_scene(after)
    return len(a) != len(b) or any(u.id != v.id or u.start != v.start for u, v in zip(a, b, strict=True))
