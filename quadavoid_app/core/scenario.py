"""Scenarios as frozen values: start, target, obstacles and every parameter.

Edits return new values (``scenario.with_obstacle(...)``). :func:`validate`
holds the domain rules (the bad inputs refused) that every input path shares (file,
CLI, API, viewer); type checks and unknown fields are the file layer's job.
Positions are world-frame (x east, y north, z up) in [m].
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field, replace

import numpy as np

from .bounds import MAX_VEHICLES, bound, check_bounds
from .errors import InvalidInput
from .layout import MAX_WAYPOINTS, SAFETY_NAMES, SHAPE_CYLINDER, SHAPE_SPHERE
from .params import (
    LAWS,
    ControllerParams,
    Environment,
    InnerLoopGains,
    PerceptionParams,
    SimParams,
    VehicleParams,
)
from .sections import clearance
from .wind import TURBULENCE

__all__ = [
    "SHAPES",
    "Column",
    "Facets",
    "Obstacle",
    "ObstaclePath",
    "Scenario",
    "SwarmVehicle",
    "validate",
    "check_name",
    "LIMITS",
]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Limits:
    """Bounds that keep one request from tying up the machine."""

    max_obstacles: int = 64
    """Most obstacles in one scenario."""
    max_duration: float = bound("sim.duration").high
    """Longest simulated duration in [s]: an hour (core/bounds.py)."""
    max_dt: float = bound("sim.dt").high
    """Largest physics step in [s] (core/bounds.py)."""
    max_log_rate: float = bound("sim.log_rate").high
    """Highest trajectory sampling rate in [Hz] (core/bounds.py)."""
    max_coordinate: float = 1.0e4
    """Largest |coordinate| in [m]."""
    max_steps: int = 3_600_000
    """Most physics steps in one run (duration / dt): an hour at the default dt of 1 ms."""
    max_samples: int = 200_000
    """Most logged samples in one run (duration x log_rate)."""
    max_obstacle_speed: float = 100.0
    """Largest obstacle speed (each velocity component, or along a path) in [m/s]."""


LIMITS = Limits()

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}\Z")  # \Z: "$" would let a final newline in


@dataclass(frozen=True)
class ObstaclePath:
    """A polyline an obstacle follows at constant speed, from its first waypoint."""

    waypoints: tuple[Vec3, ...]
    """At least two points in [m]; the obstacle's ``position`` is where it is at t = 0
    and the polyline is shifted so that its first point lies there."""
    speed: float
    """Speed along the polyline in [m/s], >= 0."""
    loop: bool = True
    """After the last waypoint, go on to the first and round again; else stop there."""


SHAPES = ("sphere", "cylinder", "mesh")
"""Obstacle shapes, as scenario files name them."""


@dataclass(frozen=True)
class Column:
    """One vertical cylinder of the stack that covers a mesh, in the mesh's own
    frame (before its yaw, scale and position)."""

    x: float
    """Axis x in [m]."""
    y: float
    """Axis y in [m]."""
    radius: float
    """Radius in [m]."""
    z_lo: float
    """Bottom face's height in [m]."""
    z_hi: float
    """Top face's height in [m]."""


@dataclass(frozen=True, eq=False)
class Facets:
    """A mesh's own triangles, in its own frame (before its yaw, scale and position):
    what collision and clearance are measured against (core/facets.py)."""

    corners: np.ndarray
    """(n, 3, 3): each triangle's three corners (x, y, z) in [m]; not written to."""

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Facets) and (
            other is self or np.array_equal(self.corners, other.corners))

    def __hash__(self) -> int:
        return hash(self.corners.tobytes())

    def placed(self, position: Vec3, yaw: float, scale: float) -> np.ndarray:
        """The corners (n, 3, 3) [m] in the world frame: scaled, turned by ``yaw`` [rad]
        about +z, then moved to ``position``, as :meth:`Obstacle.rows` places the columns."""
        c, s = math.cos(yaw), math.sin(yaw)
        v = self.corners * scale
        out = np.empty_like(v)
        out[..., 0] = position[0] + (c * v[..., 0] - s * v[..., 1])
        out[..., 1] = position[1] + (s * v[..., 0] + c * v[..., 1])
        out[..., 2] = position[2] + v[..., 2]
        return out


Row = tuple[int, float, float, float, float, float, float]
"""One obstacle row of the kernel: (shape code, x, y, z, R_ob, base, top), see core.layout."""


@dataclass(frozen=True)
class Obstacle:
    """An obstacle: a sphere (the paper's), a vertical cylinder, or a mesh, at rest or
    moving (deterministically in simulated time; every part of it alike)."""

    id: str
    """Unique id within the scenario, e.g. ``"O1"``."""
    position: Vec3
    """Sphere: centre; cylinder: centre of its bottom face (z is ``base_z``);
    mesh: where its own origin sits; world frame at t = 0, in [m]."""
    radius: float
    """R_ob in [m]: the sphere's or cylinder's radius; for a mesh, its largest
    covering circle's (derived from ``columns``)."""
    shape: str = "sphere"
    """One of :data:`SHAPES`."""
    height: float = 0.0
    """Cylinder: its height in [m] (the axis runs from z up to z + height)."""
    mesh: str = ""
    """Mesh: its file, relative to the scenarios folder (``meshes/block.stl``)."""
    yaw: float = 0.0
    """Mesh: rotation about +z in [rad]."""
    scale: float = 1.0
    """Mesh: uniform scale factor."""
    columns: tuple[Column, ...] = ()
    """Mesh: the stack of cylinders covering it, in its own frame (quadavoid_app.shapes)."""
    facets: Facets | None = None
    """Mesh: its own triangles; collision and clearance are measured against them
    (without them, against the covering, which contains the mesh)."""
    velocity: Vec3 | None = None
    """Constant velocity in [m/s]; None (and no path) for an obstacle at rest."""
    path: ObstaclePath | None = None
    """A polyline to follow instead of a constant velocity."""

    @property
    def moving(self) -> bool:
        """True if the obstacle ever moves."""
        if self.path is not None:
            return self.path.speed > 0.0
        return self.velocity is not None and any(v != 0.0 for v in self.velocity)

    @property
    def base_z(self) -> float:
        """Cylinder: altitude of its bottom face in [m]."""
        return self.position[2]

    def rows(self) -> list[Row]:
        """The kernel rows of this obstacle: one for a sphere or cylinder, one per
        covering column for a mesh, in the world frame."""
        x, y, z = self.position
        if self.shape == "sphere":
            return [(SHAPE_SPHERE, x, y, z, self.radius, z, z)]
        if self.shape == "cylinder":
            return [(SHAPE_CYLINDER, x, y, z + 0.5 * self.height, self.radius, z, z + self.height)]
        c, s, k = math.cos(self.yaw), math.sin(self.yaw), self.scale
        return [(SHAPE_CYLINDER, x + k * (c * col.x - s * col.y), y + k * (s * col.x + c * col.y),
                 z + k * 0.5 * (col.z_lo + col.z_hi), k * col.radius, z + k * col.z_lo,
                 z + k * col.z_hi)
                for col in self.columns]


@dataclass(frozen=True)
class SwarmVehicle:
    """One vehicle of a scene of several (``Scenario.vehicles``)."""

    id: str
    """Unique id within the scenario, e.g. ``"A"``; events name the others by it."""
    start: Vec3
    """Start position in [m]."""
    target: Vec3
    """Target position in [m]."""
    controller: ControllerParams | None = None
    """Its own guidance parameters; None: the scenario's."""
    start_speed: float = 2.0
    """Initial speed along the start heading in [m/s]."""
    start_heading: float | None = None
    """Initial heading in [rad]; None means the bearing to its target."""


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs."""

    name: str
    """Plain file name (no separators), e.g. ``paper-single-left``."""
    start: Vec3
    """Start position in [m]."""
    target: Vec3
    """Target position T in [m]; its z is the altitude held."""
    obstacles: tuple[Obstacle, ...]
    """The obstacles, in file order."""
    title: str = ""
    """Human-readable title."""
    start_speed: float = 2.0
    """Initial speed along the start heading in [m/s]."""
    start_heading: float | None = None
    """Initial heading in [rad]; None means the bearing to the target."""
    controller: ControllerParams = field(default_factory=ControllerParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    inner: InnerLoopGains = field(default_factory=InnerLoopGains)
    sim: SimParams = field(default_factory=SimParams)
    environment: Environment = field(default_factory=Environment)
    perception: PerceptionParams = field(default_factory=PerceptionParams)
    vehicles: tuple[SwarmVehicle, ...] = ()
    """Several vehicles in one scene (start, target and controller each); empty: one
    vehicle, from ``start`` to ``target``. With vehicles, ``start`` and ``target`` are
    the first one's."""
    vehicle_id: str = ""
    """Which of a scene's vehicles this is (:meth:`flights`); "" for a scene of one."""

    @property
    def n_vehicles(self) -> int:
        """Vehicles in the scene."""
        return max(1, len(self.vehicles))

    def flights(self) -> tuple[Scenario, ...]:
        """One scenario per vehicle: this one for a scene of one; for a scene of several,
        each vehicle's start, target and controller in this scenario, with its id."""
        if not self.vehicles:
            return (self,)
        return tuple(replace(self, start=v.start, target=v.target, start_speed=v.start_speed,
                             start_heading=v.start_heading,
                             controller=v.controller or self.controller, vehicles=(),
                             vehicle_id=v.id)
                     for v in self.vehicles)

    @property
    def heading0(self) -> float:
        """Initial heading in [rad]."""
        if self.start_heading is not None:
            return self.start_heading
        return math.atan2(self.target[1] - self.start[1], self.target[0] - self.start[0])

    def obstacle(self, obstacle_id: str) -> Obstacle:
        """The obstacle with this id (KeyError if none)."""
        for ob in self.obstacles:
            if ob.id == obstacle_id:
                return ob
        raise KeyError(obstacle_id)

    def with_obstacle(self, ob: Obstacle) -> Scenario:
        """This scenario with ``ob`` replacing the obstacle of the same id, or added."""
        obs = list(self.obstacles)
        for i, old in enumerate(obs):
            if old.id == ob.id:
                obs[i] = ob
                return replace(self, obstacles=tuple(obs))
        return replace(self, obstacles=tuple(obs) + (ob,))

    def without_obstacle(self, obstacle_id: str) -> Scenario:
        """This scenario without the obstacle ``obstacle_id`` (KeyError if none)."""
        self.obstacle(obstacle_id)
        return replace(self, obstacles=tuple(o for o in self.obstacles if o.id != obstacle_id))

    def with_target(self, position: Vec3) -> Scenario:
        """This scenario with the target moved."""
        return replace(self, target=tuple(float(c) for c in position))  # type: ignore[arg-type]

    def next_obstacle_id(self) -> str:
        """A fresh id of the form ``O<n>``."""
        taken = {o.id for o in self.obstacles}
        n = len(self.obstacles) + 1
        while f"O{n}" in taken:
            n += 1
        return f"O{n}"


def check_name(name: str, field_name: str = "name") -> str:
    """Return ``name`` if it is a plain file name, else raise InvalidInput."""
    if not isinstance(name, str) or not _NAME.match(name) or ".." in name:
        raise InvalidInput(
            field_name,
            "must be a plain name of letters, digits, '-', '_' or '.', "
            "at most 64 characters, with no path separators or '..'",
        )
    return name


def _finite(values: Iterable[float], field_name: str) -> None:
    for v in values:
        if not math.isfinite(v):
            raise InvalidInput(field_name, "must be a finite number")
        if abs(v) > LIMITS.max_coordinate:
            raise InvalidInput(field_name, f"must be within +/-{LIMITS.max_coordinate:g}")


def _positive(value: float, field_name: str) -> None:
    if not math.isfinite(value) or value <= 0.0:
        raise InvalidInput(field_name, "must be a finite number greater than 0")


def validate(sc: Scenario, *, check_start: bool = True) -> Scenario:
    """Check the domain rules every input path shares; return ``sc`` or raise InvalidInput.

    Args:
        sc: The scenario.
        check_start: Reject a start inside a boundary sphere. Live edits turn
            this off: the vehicle has left its start, and an obstacle dropped
            on the vehicle is reported as a collision, not refused.
    """
    check_name(sc.name)
    if sc.vehicles:
        return _validate_vehicles(sc, check_start)
    _finite(sc.start, "start.position")
    _finite(sc.target, "target.position")
    if sc.start_heading is not None and not math.isfinite(sc.start_heading):
        raise InvalidInput("start.heading_deg", "must be a finite number")

    c, v, s = sc.controller, sc.vehicle, sc.sim
    if c.reciprocity not in RECIPROCITY:
        raise InvalidInput("controller.reciprocity",
                           f'must be "reciprocal" or "full" (got {c.reciprocity!r})')
    if c.law not in LAWS:
        raise InvalidInput("controller.law", f"must be one of {', '.join(LAWS)} (got {c.law!r})")
    if c.escape not in ("follow", "none"):
        raise InvalidInput("controller.escape", 'must be "follow" or "none"')
    if c.safety not in SAFETY_NAMES:
        raise InvalidInput("controller.safety", f'must be "brake" or "off" (got {c.safety!r})')
    if sc.environment.wind.turbulence not in TURBULENCE:
        raise InvalidInput("environment.wind.turbulence",
                           f"must be one of {', '.join(TURBULENCE)} "
                           f"(got {sc.environment.wind.turbulence!r})")
    broken = check_bounds(sc)  # every number within its physical range (core/bounds.py)
    if broken is not None:
        raise InvalidInput(*broken)
    for where, seed in (("environment.wind.seed", sc.environment.wind.seed),
                        ("perception.seed", sc.perception.seed)):
        if seed != int(seed):
            raise InvalidInput(where, f"must be a whole number; got {seed!r}")
    if s.duration / s.dt > LIMITS.max_steps:
        raise InvalidInput("sim.dt", f"duration / dt must be at most {LIMITS.max_steps} steps")
    if s.duration * s.log_rate > LIMITS.max_samples:
        raise InvalidInput("sim.log_rate",
                           f"duration x log_rate must be at most {LIMITS.max_samples} samples")

    if len(sc.obstacles) > LIMITS.max_obstacles:
        raise InvalidInput("obstacles", f"at most {LIMITS.max_obstacles} obstacles")
    seen: set[str] = set()
    for i, ob in enumerate(sc.obstacles):
        where = f"obstacles[{i}]"
        check_name(ob.id, f"{where}.id")
        if ob.id in seen:
            raise InvalidInput(f"{where}.id", f"duplicate obstacle id {ob.id!r}")
        seen.add(ob.id)
        _finite(ob.position, f"{where}.position")
        _check_shape(ob, where, c)
        _check_motion(ob, where)
        rows = ob.rows()
        boundary = "boundary sphere" if ob.shape == "sphere" else "boundary"
        if check_start and clearance(rows, sc.start, v.radius) <= 0.0:
            raise InvalidInput("start.position", f"is inside the {boundary} of {ob.id}")
        if clearance(rows, sc.target, v.radius) <= 0.0:
            raise InvalidInput("target.position", f"is inside the {boundary} of {ob.id}")
    if math.dist(sc.start, sc.target) <= c.arrive_radius:
        raise InvalidInput("target.position", "is on the start position")
    return sc


RECIPROCITY = ("reciprocal", "full")
"""``controller.reciprocity``: how a vehicle shares the avoidance with the others (core/swarm.py)."""


def _validate_vehicles(sc: Scenario, check_start: bool) -> Scenario:
    """A scene of several vehicles: each flight by the rules of one (its fields named
    ``vehicles[k]...``), unique ids, no two starts or targets overlapping."""
    if len(sc.vehicles) > MAX_VEHICLES:
        raise InvalidInput("vehicles", f"at most {MAX_VEHICLES} vehicles in one scene "
                           f"(got {len(sc.vehicles)})")
    seen: dict[str, int] = {}
    for k, sv in enumerate(sc.vehicles):
        check_name(sv.id, f"vehicles[{k}].id")
        if sv.id in seen:
            raise InvalidInput(f"vehicles[{k}].id", f"duplicate vehicle id {sv.id!r}")
        seen[sv.id] = k
    for k, flight in enumerate(sc.flights()):
        try:
            validate(flight, check_start=check_start)
        except InvalidInput as exc:
            own = sc.vehicles[k].controller is not None and exc.field.startswith("controller.")
            if exc.field.startswith(("start.", "target.")) or own:
                raise InvalidInput(f"vehicles[{k}].{exc.field}", exc.message) from None
            raise
    gap = 2.0 * sc.vehicle.radius
    for what, points in (("start", [v.start for v in sc.vehicles]),
                         ("target", [v.target for v in sc.vehicles])):
        if what == "start" and not check_start:
            continue
        pts = np.asarray(points, dtype=float)
        order = np.argsort(pts[:, 0], kind="stable")
        for a in range(len(order)):  # sorted by x: only neighbours within gap in x are compared
            for b in range(a + 1, len(order)):
                p, q = int(order[a]), int(order[b])
                if pts[q, 0] - pts[p, 0] >= gap:
                    break
                if math.dist(points[p], points[q]) < gap:
                    late, early = max(p, q), min(p, q)
                    raise InvalidInput(
                        f"vehicles[{late}].{what}.position",
                        f"overlaps vehicle {sc.vehicles[early].id!r}'s {what} (centres "
                        f"{math.dist(points[p], points[q]):.3g} m apart, closer than 2 x "
                        f"vehicle.radius = {gap:g} m)")
    return sc


def _check_radius(radius: float, field_name: str, c: ControllerParams) -> None:
    _positive(radius, field_name)
    if not c.radius_min <= radius <= c.radius_max:
        raise InvalidInput(
            field_name,
            f"must be within [{c.radius_min:g}, {c.radius_max:g}] m "
            "(controller.radius_min/radius_max widen it)",
        )


def _check_shape(ob: Obstacle, where: str, c: ControllerParams) -> None:
    """The fields of each shape (docs/method.md, obstacles in three dimensions)."""
    if ob.shape not in SHAPES:
        raise InvalidInput(f"{where}.shape", f"must be one of {', '.join(SHAPES)}")
    if ob.shape != "mesh":
        _check_radius(ob.radius, f"{where}.radius", c)
    if ob.shape == "cylinder":
        _positive(ob.height, f"{where}.height")
        _finite((ob.height,), f"{where}.height")
    if ob.shape == "mesh":
        if not ob.columns:
            raise InvalidInput(f"{where}.mesh", "has no covering (load it through the file layer)")
        if not math.isfinite(ob.yaw):
            raise InvalidInput(f"{where}.yaw_deg", "must be a finite number")
        _positive(ob.scale, f"{where}.scale")
        if ob.scale > 100.0:
            raise InvalidInput(f"{where}.scale", "must be at most 100")
        widest = max(ob.scale * col.radius for col in ob.columns)
        if widest > c.radius_max:
            raise InvalidInput(
                f"{where}.scale",
                f"makes the covering circles of {ob.mesh} up to {widest:.2f} m wide in radius, "
                f"above controller.radius_max = {c.radius_max:g} m (widen it)")


def _check_motion(ob: Obstacle, where: str) -> None:
    if ob.velocity is not None and ob.path is not None:
        raise InvalidInput(f"{where}.velocity", "give either a velocity or a path, not both")
    if ob.velocity is not None:
        if len(ob.velocity) != 3:
            raise InvalidInput(f"{where}.velocity", "must be [vx, vy, vz] in m/s")
        for v in ob.velocity:
            if not math.isfinite(v) or abs(v) > LIMITS.max_obstacle_speed:
                raise InvalidInput(f"{where}.velocity", "must be finite numbers within "
                                   f"+/-{LIMITS.max_obstacle_speed:g} m/s")
    if ob.path is not None:
        wps = ob.path.waypoints
        if not 2 <= len(wps) <= MAX_WAYPOINTS:
            raise InvalidInput(f"{where}.path.waypoints",
                               f"must hold 2 to {MAX_WAYPOINTS} points [x, y, z]")
        for k, wp in enumerate(wps):
            if len(wp) != 3:
                raise InvalidInput(f"{where}.path.waypoints[{k}]", "must be [x, y, z] in m")
            _finite(wp, f"{where}.path.waypoints[{k}]")
        sp = ob.path.speed
        if not math.isfinite(sp) or not 0.0 <= sp <= LIMITS.max_obstacle_speed:
            raise InvalidInput(f"{where}.path.speed",
                               f"must be a finite number in [0, {LIMITS.max_obstacle_speed:g}] m/s")

