"""The state view: what the live session shows, built from the fleet's readout.

One :class:`SessionPublic` per snapshot: the vehicle (row 0 of the fleet), its
guidance and each obstacle as the guidance last saw it, the ghost (row 1) if one
flies, and the session's own facts (:class:`Facts`). In a scene of several vehicles
the readouts are the selected vehicle's, every vehicle is listed (:class:`VehiclePublic`)
and the others are the selected one's ``neighbours``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

from ..core import Event, FleetState, Obstacle, Scenario, VehicleReadout
from ..core.readout import ObstacleReadout
from ..core.simulate import obstacle_displacement
from ..core.transforms import euler_to_quat_wxyz
from .schema import (
    GhostPublic,
    Mode,
    ObstacleStateName,
    ObstacleStatePublic,
    OutcomeName,
    Point,
    SessionPublic,
    ShapeName,
    VehiclePublic,
)

__all__ = ["Facts", "StateView", "position_at"]


@dataclass(frozen=True)
class Facts:
    """What the session itself adds to a snapshot of the flight."""

    version: int
    epoch: int
    playing: bool
    time_scale: float
    warnings: tuple[str, ...]
    cursor: float | None
    live_t: float
    history_start: float
    replay: str | None
    can_undo: bool
    can_redo: bool
    ghost_law: str | None
    warming: bool
    selected: int = 0
    """The fleet row of the selected vehicle (a scene of several)."""


def position_at(ob: Obstacle, t: float) -> Point:
    """Where obstacle ``ob`` is at time t [s] (its position for one at rest)."""
    if not ob.moving:
        return ob.position
    d = obstacle_displacement(ob, t)
    return (ob.position[0] + d[0], ob.position[1] + d[1], ob.position[2] + d[2])


def _quat(euler: tuple[float, float, float]) -> tuple[float, float, float, float]:
    w, x, y, z = (float(q) for q in euler_to_quat_wxyz(*euler))
    return (w, x, y, z)


class StateView:
    """Builds the snapshots, numbering them (``seq``)."""

    def __init__(self) -> None:
        self._seq = 0

    def build(self, sc: Scenario, flight: FleetState, t: float, events: tuple[tuple[Event, ...], ...],
              observed: bool, facts: Facts) -> SessionPublic:
        """The state of ``flight`` (row 0 the vehicle, row 1 the ghost) flown in ``sc`` at time
        ``t`` [s]; ``observed``: the obstacles were observed afresh since the guidance's last
        update (an edit while paused)."""
        row = facts.selected if sc.vehicles and facts.selected < flight.vehicles else 0
        v = flight.vehicle(row)
        rows = flight.obstacle_rows(row)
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
            mine = [r for r, o in enumerate(owner) if o == k]
            # a mesh shows its nearest column's geometry, and all its section circles
            near = rows[min(mine, key=lambda r: rows[r].gap)]
            obstacles.append(ObstacleStatePublic(
                id=ob.id, position=position_at(ob, t), radius=ob.radius,
                boundary_radius=sc.vehicle.radius + ob.radius,
                distance=near.distance, bearing=near.bearing, alpha=near.alpha, beta=near.beta,
                state=cast(ObstacleStateName, near.state), group=near.group,
                colliding=near.colliding, shape=cast(ShapeName, ob.shape),
                sections=tuple((float(row_xy[r][0]), float(row_xy[r][1]), rows[r].section_radius)
                               for r in mine if rows[r].section_radius > 0.0),
            ))
        others = _others(sc, row)
        tracked = _named(ids, others, owner, v.tracked_row) if v.tracking else None
        focus = owner[v.focus_row] if 0 <= v.focus_row < len(owner) else -1
        alpha, beta, e, distance = v.alpha, v.beta, v.e, v.focus_distance
        if observed and 0 <= focus < len(ids):
            # An edit while paused: the geometry of the focus is fresh (observed where the
            # vehicle stands), the guidance's own numbers are from before the edit.
            seen = rows[v.focus_row]
            distance, alpha = seen.distance, seen.alpha
            alone = sum(1 for o in obstacles if o.group == obstacles[focus].group) <= 1
            if alone and math.isfinite(beta):
                beta = math.copysign(seen.beta, beta)
            if math.isfinite(e):
                e = beta - alpha
        self._seq += 1
        ghost = None
        if flight.vehicles > 1 and facts.ghost_law and not sc.vehicles:
            ghost = self._ghost(flight.vehicle(1), facts.ghost_law, events[1])
        vehicles: tuple[VehiclePublic, ...] = ()
        neighbours: tuple[ObstacleStatePublic, ...] = ()
        start = sc.start
        if sc.vehicles:
            vehicles = _vehicles(sc, flight, owner, ids)
            neighbours = _neighbours(sc, flight, rows[len(owner):], others)
            start = sc.vehicles[row].start
        return SessionPublic(
            scenario=sc.name, version=facts.version, epoch=facts.epoch, seq=self._seq,
            t=t, playing=facts.playing, time_scale=facts.time_scale, mode=cast(Mode, v.mode),
            outcome=v.outcome, position=v.position, velocity=v.velocity, euler=v.euler,
            quat_wxyz=_quat(v.euler), speed=v.speed, yaw_rate=v.yaw_rate,
            heading=v.heading, omega_cmd=v.omega_cmd, speed_cmd=v.speed_cmd, tracked=tracked,
            side={1: "left", -1: "right"}.get(v.side) if tracked else None,
            focus=ids[focus] if 0 <= focus < len(ids) else None,
            alpha=alpha, beta=beta, e=e, distance=distance, clearance=v.clearance,
            min_clearance=v.min_clearance, start=start, target=v.target,
            d_detect=sc.controller.d_detect, d_active=sc.controller.d_active,
            obstacles=tuple(obstacles), events=events[row], rotor_speeds=v.rotor_speeds,
            warnings=facts.warnings, title=sc.title, cursor=facts.cursor, live_t=facts.live_t,
            history_start=facts.history_start, replay=facts.replay,
            can_undo=facts.can_undo and facts.replay is None,
            can_redo=facts.can_redo and facts.replay is None,
            law=(sc.vehicles[row].controller or sc.controller).law if sc.vehicles else sc.controller.law,
            end_t=v.end_t, ghost=ghost, ended=flight.ended(), warming=facts.warming,
            vehicle=sc.vehicles[row].id if sc.vehicles else None, vehicles=vehicles,
            neighbours=neighbours,
        )

    @staticmethod
    def _ghost(g: VehicleReadout, law: str, events: tuple[Event, ...]) -> GhostPublic:
        return GhostPublic(
            law=law, position=g.position, velocity=g.velocity, quat_wxyz=_quat(g.euler),
            mode=cast(Mode, g.mode), outcome=cast(OutcomeName | None, g.outcome), end_t=g.end_t,
            speed=g.speed, yaw_rate=g.yaw_rate, clearance=g.clearance,
            min_clearance=g.min_clearance, events=events,
        )


def _others(sc: Scenario, row: int) -> list[str]:
    """The ids of the vehicles in row ``row``'s neighbour slots, in slot order (every other
    vehicle of the scene: the live session flies scenes whose slots are all pairs)."""
    return [v.id for k, v in enumerate(sc.vehicles) if k != row]


def _named(ids: list[str], others: list[str], owner: list[int], kernel_row: int) -> str | None:
    """The obstacle or vehicle of a kernel row (None: none)."""
    if 0 <= kernel_row < len(owner):
        return ids[owner[kernel_row]]
    q = kernel_row - len(owner)
    return others[q] if 0 <= q < len(others) else None


def _vehicles(sc: Scenario, flight: FleetState, owner: list[int],
              ids: list[str]) -> tuple[VehiclePublic, ...]:
    out = []
    for k, sv in enumerate(sc.vehicles):
        v = flight.vehicle(k)
        out.append(VehiclePublic(
            id=sv.id, law=(sv.controller or sc.controller).law, position=v.position,
            velocity=v.velocity, quat_wxyz=_quat(v.euler), mode=cast(Mode, v.mode),
            outcome=cast(OutcomeName | None, v.outcome), end_t=v.end_t, speed=v.speed,
            clearance=v.clearance, min_clearance=v.min_clearance, start=sv.start, target=v.target,
            focus=_named(ids, _others(sc, k), owner, v.focus_row)))
    return tuple(out)


def _neighbours(sc: Scenario, flight: FleetState, slots: list[ObstacleReadout],
                others: list[str]) -> tuple[ObstacleStatePublic, ...]:
    """The other vehicles as the selected one's guidance saw them: slot q holds others[q]."""
    row_of = {v.id: k for k, v in enumerate(sc.vehicles)}
    r = sc.vehicle.radius
    out = []
    for seen, vid in zip(slots, others, strict=False):
        p = flight.vehicle(row_of[vid]).position
        out.append(ObstacleStatePublic(
            id=vid, position=p, radius=r, boundary_radius=seen.boundary, distance=seen.distance,
            bearing=seen.bearing, alpha=seen.alpha, beta=seen.beta,
            state=cast(ObstacleStateName, seen.state), group=seen.group, colliding=seen.colliding,
            shape="sphere",
            sections=((p[0], p[1], seen.section_radius),) if seen.section_radius > 0.0 else ()))
    return tuple(out)
