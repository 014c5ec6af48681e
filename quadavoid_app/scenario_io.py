"""Scenario files: pydantic schema at the boundary, frozen values inside.

Files use degrees and the field names of the scenario format; :func:`scenario_from_dict` turns
one into a validated :class:`~quadavoid_app.core.Scenario` and
:func:`scenario_to_dict` turns one back. Unknown fields are errors. Every
error is an :class:`~quadavoid_app.errors.InvalidInput` naming the field by
its dotted path (``obstacles[0].radius``).

Saving writes a temporary file beside the target and renames it over the
old one, so a failed or rejected write leaves the old file whole.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError

from .core import (
    ControllerParams,
    Environment,
    InnerLoopGains,
    Obstacle,
    ObstaclePath,
    PerceptionParams,
    Scenario,
    SimParams,
    SwarmVehicle,
    VehicleParams,
    WindParams,
    check_name,
    validate,
)
from .errors import InvalidInput, NotFound
from .files import write_atomically
from .paths import shipped_scenario_dir, user_scenario_dir
from .validation import invalid_input

__all__ = [
    "ScenarioFile",
    "dump_file_model",
    "scenario_from_dict",
    "scenario_to_dict",
    "load_scenario",
    "load_named_scenario",
    "save_scenario",
    "remove_leftover_saves",
    "write_atomically",
    "delete_scenario",
    "list_scenarios",
    "scenario_path",
    "find_scenario_file",
    "scenario_folders",
    "default_scenario_dir",
    "apply_overrides",
    "MAX_FILE_BYTES",
]

MAX_FILE_BYTES = 1_000_000
"""Largest scenario file or body accepted, in bytes."""

_V, _C, _G, _S = VehicleParams(), ControllerParams(), InnerLoopGains(), SimParams()
_W, _Q = WindParams(), PerceptionParams()


def _deg(rad: float) -> float:
    """Degrees for a file, rounded so that 3 deg comes back as 3, not 2.9999999999999996."""
    return round(math.degrees(rad), 10)


Num = Annotated[float, Field(strict=True)]
"""A number in a file: an int or a float, never a bool or a string."""



def _triple(v: Any) -> Any:
    if not isinstance(v, (list, tuple)):
        raise ValueError(f"must be a list of 3 numbers [x, y, z] (got {str(v)[:40]!r})")
    return v


def _flag(v: Any) -> Any:
    if not isinstance(v, bool):
        raise ValueError(f"must be true or false (got {str(v)[:40]!r})")
    return v


Vec3 = Annotated[tuple[Num, Num, Num], BeforeValidator(_triple)]
"""A point or vector in a file: a list of 3 numbers."""
Flag = Annotated[bool, BeforeValidator(_flag)]
"""A yes/no in a file: true or false, never a string or a number."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=True)


class StartModel(_Strict):
    position: Vec3 = Field(description="Start position [m].", examples=[[1, 1, 10]])
    speed: Num = Field(2.0, description="Initial speed along the start heading [m/s].")
    heading_deg: Num | None = Field(None, description="Initial heading [deg]; default: towards the target.")


class TargetModel(_Strict):
    position: Vec3 = Field(description="Target position T [m]; its z is the altitude held.")


class PathModel(_Strict):
    waypoints: list[Vec3] = Field(description="Polyline of at least two points [m]; the "
                                  "obstacle starts at the first (or at its position, the "
                                  "polyline shifted there).")
    speed: Num = Field(description="Speed along the polyline [m/s], >= 0.")
    loop: Flag = Field(True, description="Round again from the last waypoint to the first; "
                                         "false: stop at the last.")


class ObstacleModel(_Strict):
    id: str = Field(description="Unique id.", examples=["O1"])
    shape: Literal["sphere", "cylinder", "mesh"] = Field(
        "sphere", description="sphere (default), vertical cylinder, or mesh.")
    position: Vec3 | None = Field(None, description="At t = 0; sphere: centre; cylinder: "
                                  "centre of its base; mesh: where its origin sits [m]. With "
                                  "a path it defaults to the first waypoint.")
    radius: Num | None = Field(None, description="R_ob [m] (sphere, cylinder).")
    base_z: Num | None = Field(None, description="Cylinder: altitude of its base [m] "
                                                 "(position's z; either may be given).")
    height: Num | None = Field(None, description="Cylinder: height [m].")
    mesh: str | None = Field(None, description="Mesh: file relative to the scenarios folder, "
                                               "STL, OBJ, PLY or GLB.", examples=["meshes/block.stl"])
    yaw_deg: Num | None = Field(None, description="Mesh: rotation about +z [deg].")
    scale: Num | None = Field(None, description="Mesh: uniform scale.")
    velocity: Vec3 | None = Field(None, description="Constant velocity [m/s] (any shape; a "
                                  "mesh moves whole).")
    path: PathModel | None = Field(None, description="A polyline to follow at constant speed "
                                   "(any shape; a mesh moves whole).")


_SHAPE_FIELDS = {
    "sphere": {"radius"},
    "cylinder": {"radius", "base_z", "height"},
    "mesh": {"mesh", "yaw_deg", "scale"},
}
_REQUIRED = {"sphere": ("radius",), "cylinder": ("radius", "height"), "mesh": ("mesh",)}


def _vec(v: Any) -> tuple[float, float, float]:
    return tuple(float(x) for x in v)  # type: ignore[return-value]


def _motion(o: ObstacleModel, where: str) -> dict[str, Any]:
    """The motion fields of one file obstacle as Obstacle keywords."""
    path = None
    if o.path is not None:
        if len(o.path.waypoints) < 2:
            raise InvalidInput(f"{where}.path.waypoints", "must hold at least 2 points")
        path = ObstaclePath(tuple(_vec(w) for w in o.path.waypoints), float(o.path.speed),
                            o.path.loop)
    velocity = None if o.velocity is None else _vec(o.velocity)
    return {"velocity": velocity, "path": path}


def _obstacle(o: ObstacleModel, where: str, directory: Path | None) -> Obstacle:
    """One file obstacle as a core value; a mesh is covered by :mod:`.shapes`."""
    given = {k for k in ("radius", "base_z", "height", "mesh", "yaw_deg", "scale")
             if getattr(o, k) is not None}
    for k in sorted(given - _SHAPE_FIELDS[o.shape]):
        raise InvalidInput(f"{where}.{k}", f"is not a field of a {o.shape}")
    for k in _REQUIRED[o.shape]:
        if getattr(o, k) is None:
            raise InvalidInput(f"{where}.{k}", f"is required for a {o.shape}")
    motion = _motion(o, where)
    if o.position is not None:
        x, y, z = _vec(o.position)
    elif motion["path"] is not None:
        x, y, z = motion["path"].waypoints[0]
    else:
        raise InvalidInput(f"{where}.position", "is required (or a path)")
    if o.shape == "mesh":
        from .shapes import mesh_covering  # trimesh and shapely only when a mesh is used

        assert o.mesh is not None
        cover = mesh_covering(o.mesh, scenario_folders(directory), f"{where}.mesh")
        scale = 1.0 if o.scale is None else o.scale
        return Obstacle(o.id, (x, y, z), scale * max(c.radius for c in cover.columns), shape="mesh",
                        mesh=o.mesh, yaw=math.radians(o.yaw_deg or 0.0), scale=scale,
                        columns=cover.columns, facets=cover.facets, **motion)
    assert o.radius is not None
    if o.shape == "cylinder":
        if o.base_z is not None and o.base_z != z:
            raise InvalidInput(f"{where}.base_z", "must equal position's z (the base), or be left out")
        assert o.height is not None
        return Obstacle(o.id, (x, y, z), o.radius, shape="cylinder", height=o.height, **motion)
    return Obstacle(o.id, (x, y, z), o.radius, **motion)


def obstacle_to_dict(o: Obstacle) -> dict[str, Any]:
    """The file form of one obstacle (only the fields its shape and motion have)."""
    out: dict[str, Any] = {"id": o.id}
    if o.shape != "sphere":
        out["shape"] = o.shape
    out["position"] = list(o.position)
    if o.shape == "mesh":
        out.update(mesh=o.mesh, yaw_deg=_deg(o.yaw), scale=o.scale)
    else:
        out["radius"] = o.radius
    if o.shape == "cylinder":
        out.update(base_z=o.base_z, height=o.height)
    if o.velocity is not None:
        out["velocity"] = list(o.velocity)
    if o.path is not None:
        out["path"] = {"waypoints": [list(w) for w in o.path.waypoints],
                       "speed": o.path.speed, "loop": o.path.loop}
    return out


class ControllerModel(_Strict):
    k1: Num = _C.k1
    k2: Num = _C.k2
    d_detect: Num = _C.d_detect
    d_active: Num = _C.d_active
    cruise_speed: Num = _C.cruise_speed
    max_speed: Num = _C.max_speed
    max_yaw_rate_deg: Num = _deg(_C.max_yaw_rate)
    radius_min: Num = _C.radius_min
    radius_max: Num = _C.radius_max
    completion_margin_deg: Num = _deg(_C.completion_margin)
    guard_margin_deg: Num = _deg(_C.guard_margin)
    max_accel: Num = _C.max_accel
    barrier_rate: Num = _C.barrier_rate
    kp_heading: Num = _C.kp_heading
    stop_radius: Num = _C.stop_radius
    arrive_radius: Num = _C.arrive_radius
    arrive_speed: Num = _C.arrive_speed
    stuck_window: Num = _C.stuck_window
    stuck_progress: Num = _C.stuck_progress
    law: str = Field(default=_C.law, description="Guidance law: thanh2018, thanh2018-relative, apf or vo.")
    apf_repulsion: Num = _C.apf_repulsion
    vo_horizon: Num = _C.vo_horizon
    vo_margin: Num = _C.vo_margin
    relative_min_speed: Num = _C.relative_min_speed
    relative_clearance: Num = _C.relative_clearance
    stuck_radius: Num = _C.stuck_radius
    escape: Literal["follow", "none"] = "follow"
    safety: Literal["brake", "off"] = Field(
        default="brake", description="The safety layer after the laws: brake (default) or off.")
    follow_clearance: Num = _C.follow_clearance
    reciprocity: Literal["reciprocal", "full"] = "reciprocal"


class VehicleModel(_Strict):
    radius: Num = _V.radius
    mass: Num = _V.mass
    inertia: Vec3 = _V.inertia
    gravity: Num = _V.gravity
    arm_length: Num = _V.arm_length
    thrust_coefficient: Num = _V.thrust_coefficient
    drag_coefficient: Num = _V.drag_coefficient
    rotor_inertia: Num = _V.rotor_inertia
    rotor_speed_min: Num = _V.rotor_speed_min
    rotor_speed_max: Num = _V.rotor_speed_max
    max_tilt_deg: Num = _deg(_V.max_tilt)
    air_drag: Vec3 = _V.air_drag


class InnerModel(_Strict):
    kp_velocity: Num = _G.kp_velocity
    ki_velocity: Num = _G.ki_velocity
    kp_attitude: Num = _G.kp_attitude
    kp_rate: Num = _G.kp_rate
    kp_yaw: Num = _G.kp_yaw
    kp_yaw_rate: Num = _G.kp_yaw_rate
    kp_altitude: Num = _G.kp_altitude
    kp_climb: Num = _G.kp_climb
    ki_climb: Num = _G.ki_climb
    max_climb_rate: Num = _G.max_climb_rate
    max_yaw_torque: Num = _G.max_yaw_torque


class SimModel(_Strict):
    dt: Num = _S.dt
    duration: Num = _S.duration
    control_rate: Num = _S.control_rate
    log_rate: Num = _S.log_rate


class WindModel(_Strict):
    """The wind (core/wind.py): a steady vector [m/s], Dryden turbulence at the target's
    altitude (none, light, moderate or severe) and its seed (a whole number)."""

    velocity: Vec3 = _W.velocity
    turbulence: str = _W.turbulence
    seed: Num = _W.seed


class EnvironmentModel(_Strict):
    wind: WindModel = Field(default_factory=WindModel)


class PerceptionModel(_Strict):
    """What the guidance knows (core/guidance/estimate.py): noise (standard deviations, per
    axis) and biases [m, m/s], the latency [s], the frame rate [Hz] (0: every update), the
    chance of a missed obstacle per frame, and the seed (a whole number)."""

    seed: Num = _Q.seed
    position_noise: Num = _Q.position_noise
    velocity_noise: Num = _Q.velocity_noise
    obstacle_noise: Num = _Q.obstacle_noise
    obstacle_bias: Vec3 = _Q.obstacle_bias
    radius_noise: Num = _Q.radius_noise
    radius_bias: Num = _Q.radius_bias
    obstacle_velocity_noise: Num = _Q.obstacle_velocity_noise
    obstacle_velocity_bias: Vec3 = _Q.obstacle_velocity_bias
    latency: Num = _Q.latency
    rate: Num = _Q.rate
    miss_probability: Num = _Q.miss_probability


def _placed(v: Any) -> Any:
    """A vehicle's start or target given as a bare [x, y, z] is its position."""
    return {"position": v} if isinstance(v, (list, tuple)) else v


class SwarmVehicleModel(_Strict):
    id: str = Field(description="Unique id among the vehicles.", examples=["A"])
    start: Annotated[StartModel, BeforeValidator(_placed)] = Field(
        description="As the scenario's start ({position, speed, heading_deg}), or a bare [x, y, z].")
    target: Annotated[TargetModel, BeforeValidator(_placed)] = Field(
        description="As the scenario's target ({position}), or a bare [x, y, z].")
    controller: dict[str, Any] | None = Field(
        None, description="This vehicle's own controller fields, over the scenario's.")


class ScenarioFile(_Strict):
    """A scenario file. Only name, start, target and obstacles are required."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=True,
        json_schema_extra={
            "examples": [{
                "name": "paper-single-left",
                "title": "Paper, single obstacle, target (11, 23)",
                "start": {"position": [1, 1, 10], "speed": 2.0},
                "target": {"position": [11, 23, 10]},
                "obstacles": [{"id": "O1", "position": [8, 15, 10], "radius": 2.0}],
            }]
        },
    )

    name: str
    title: str = ""
    start: StartModel | None = Field(None, description="The vehicle's start (one vehicle).")
    target: TargetModel | None = Field(None, description="The vehicle's target (one vehicle).")
    vehicles: list[SwarmVehicleModel] | None = Field(
        None, description="Several vehicles in one scene, in place of start and target.")
    obstacles: list[ObstacleModel]
    controller: ControllerModel = Field(default_factory=ControllerModel)
    vehicle: VehicleModel = Field(default_factory=VehicleModel)
    inner: InnerModel = Field(default_factory=InnerModel)
    sim: SimModel = Field(default_factory=SimModel)
    environment: EnvironmentModel = Field(default_factory=EnvironmentModel)
    perception: PerceptionModel = Field(default_factory=PerceptionModel)


def parse_file_model(data: Any) -> ScenarioFile:
    """Parse a dict into :class:`ScenarioFile` (types, unknown fields) or raise InvalidInput."""
    if not isinstance(data, dict):
        raise InvalidInput("", "a scenario must be a JSON object")
    try:
        return ScenarioFile.model_validate(data)
    except ValidationError as exc:
        raise invalid_input(exc) from None


def dump_file_model(m: ScenarioFile) -> dict[str, Any]:
    """The JSON form of a parsed file, every default filled in, and each obstacle with
    its own shape's fields only (a sphere: id, shape, position, radius)."""
    out = m.model_dump(mode="json")
    out["obstacles"] = [{k: v for k, v in ob.items() if v is not None} for ob in out["obstacles"]]
    for key in ("start", "target", "vehicles"):
        if out.get(key) is None:
            out.pop(key, None)
    for v in out.get("vehicles", []):
        if v.get("controller") is None:
            v.pop("controller", None)
    return out


def _section_to_params(section: BaseModel, cls: type) -> Any:
    """A file section as its params dataclass: ``x_deg`` fields become ``x`` in radians."""
    values: dict[str, Any] = {}
    for name, value in section.model_dump().items():
        if name.endswith("_deg"):
            values[name.removesuffix("_deg")] = math.radians(value)
        else:
            values[name] = tuple(value) if isinstance(value, list) else value
    return cls(**values)


def _params_to_section(params: Any, model: type[BaseModel]) -> dict[str, Any]:
    """A params dataclass as its file section: radians become degrees in ``x_deg`` fields."""
    out: dict[str, Any] = {}
    for name in model.model_fields:
        if name.endswith("_deg"):
            out[name] = _deg(getattr(params, name.removesuffix("_deg")))
        else:
            value = getattr(params, name)
            out[name] = list(value) if isinstance(value, tuple) else value
    return out


def model_to_scenario(m: ScenarioFile, directory: Path | None = None) -> Scenario:
    """Convert a parsed file model to a validated Scenario (degrees -> radians);
    mesh files resolve inside ``directory`` (default: the scenarios folder)."""
    controller = _section_to_params(m.controller, ControllerParams)
    vehicle = _section_to_params(m.vehicle, VehicleParams)
    inner = _section_to_params(m.inner, InnerLoopGains)
    sim = _section_to_params(m.sim, SimParams)
    vehicles = _vehicles(m)
    if vehicles:
        start, target = vehicles[0].start, vehicles[0].target
        speed, heading = vehicles[0].start_speed, vehicles[0].start_heading
    else:
        if m.start is None:
            raise InvalidInput("start", "is required (or vehicles, for several)")
        if m.target is None:
            raise InvalidInput("target", "is required (or vehicles, for several)")
        start, target = _vec(m.start.position), _vec(m.target.position)
        speed = m.start.speed
        heading = None if m.start.heading_deg is None else math.radians(m.start.heading_deg)
    environment = Environment(wind=_section_to_params(m.environment.wind, WindParams))
    perception = _section_to_params(m.perception, PerceptionParams)
    sc = Scenario(
        name=m.name,
        title=m.title,
        start=start,
        start_speed=speed,
        start_heading=heading,
        target=target,
        obstacles=tuple(_obstacle(o, f"obstacles[{k}]", directory) for k, o in enumerate(m.obstacles)),
        controller=controller, vehicle=vehicle, inner=inner, sim=sim, vehicles=vehicles,
        environment=environment, perception=perception,
    )
    return validate(sc)


def _vehicles(m: ScenarioFile) -> tuple[SwarmVehicle, ...]:
    """The file's vehicles as core values, each controller over the scenario's."""
    if m.vehicles is None:
        return ()
    if m.start is not None or m.target is not None:
        raise InvalidInput("vehicles", "give either start and target (one vehicle) or "
                           "vehicles, not both")
    if not m.vehicles:
        raise InvalidInput("vehicles", "must hold at least one vehicle")
    out = []
    base = m.controller.model_dump()
    for k, v in enumerate(m.vehicles):
        own = None
        if v.controller is not None:
            try:
                section = ControllerModel.model_validate({**base, **v.controller})
            except ValidationError as exc:
                err = invalid_input(exc)
                raise InvalidInput(f"vehicles[{k}].controller.{err.field}".rstrip("."),
                                   err.message) from None
            own = _section_to_params(section, ControllerParams)
        heading = v.start.heading_deg
        out.append(SwarmVehicle(v.id, _vec(v.start.position), _vec(v.target.position), own,
                                float(v.start.speed),
                                None if heading is None else math.radians(heading)))
    return tuple(out)


def scenario_from_dict(data: Any, directory: Path | None = None) -> Scenario:
    """A validated Scenario from a file's JSON object, or InvalidInput naming the field;
    mesh files resolve inside ``directory`` (default: the scenarios folder)."""
    return model_to_scenario(parse_file_model(data), directory)


def scenario_to_dict(sc: Scenario, *, full: bool = True) -> dict[str, Any]:
    """The file form of ``sc`` (degrees); ``full=False`` leaves out sections at their defaults."""
    out: dict[str, Any] = {"name": sc.name, "title": sc.title}
    if sc.vehicles:
        out["vehicles"] = [_vehicle_to_dict(v, sc.controller) for v in sc.vehicles]
    else:
        out["start"] = _start_to_dict(sc.start, sc.start_speed, sc.start_heading)
        out["target"] = {"position": list(sc.target)}
    out |= {
        "obstacles": [obstacle_to_dict(o) for o in sc.obstacles],
        "controller": _params_to_section(sc.controller, ControllerModel),
        "vehicle": _params_to_section(sc.vehicle, VehicleModel),
        "inner": _params_to_section(sc.inner, InnerModel),
        "sim": _params_to_section(sc.sim, SimModel),
        "environment": {"wind": _params_to_section(sc.environment.wind, WindModel)},
        "perception": _params_to_section(sc.perception, PerceptionModel),
    }
    if not full:
        defaults = scenario_to_dict(Scenario(sc.name, sc.start, sc.target, ()), full=True)
        for section in ("controller", "vehicle", "inner", "sim", "environment", "perception"):
            if out[section] == defaults[section]:
                del out[section]
            elif section == "environment":
                out[section] = {"wind": {k: val for k, val in out[section]["wind"].items()
                                         if defaults[section]["wind"].get(k) != val}}
            else:
                out[section] = {k: val for k, val in out[section].items()
                                if defaults[section].get(k) != val}
    return out


def _start_to_dict(position: tuple[float, float, float], speed: float,
                   heading: float | None) -> dict[str, Any]:
    start: dict[str, Any] = {"position": list(position), "speed": speed}
    if heading is not None:
        start["heading_deg"] = _deg(heading)
    return start


def _vehicle_to_dict(v: SwarmVehicle, controller: ControllerParams) -> dict[str, Any]:
    """One vehicle's file form; its controller only where it differs from the scenario's."""
    out: dict[str, Any] = {"id": v.id, "start": _start_to_dict(v.start, v.start_speed, v.start_heading),
                           "target": {"position": list(v.target)}}
    if v.controller is not None:
        own = _params_to_section(v.controller, ControllerModel)
        base = _params_to_section(controller, ControllerModel)
        diff = {k: val for k, val in own.items() if base.get(k) != val}
        if diff:
            out["controller"] = diff
    return out


def _set_dotted(data: dict[str, Any], path: str, value: Any) -> None:
    parts = path.split(".")
    node: Any = data
    for k, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            try:
                node = node[int(part)]
            except (ValueError, IndexError):
                raise InvalidInput(path, f"no element {part!r}") from None
        else:
            if part not in node or not isinstance(node[part], (dict, list)):
                if (k == 0 and part in ("controller", "vehicle", "inner", "sim", "environment",
                                        "perception")) or parts[:k + 1] == ["environment", "wind"]:
                    node[part] = {}
                else:
                    raise InvalidInput(path, f"{'.'.join(parts[:k + 1])!r} is not a section")
            node = node[part]
    last = parts[-1]
    if isinstance(node, list):
        try:
            node[int(last)] = value
        except (ValueError, IndexError):
            raise InvalidInput(path, f"no element {last!r}") from None
    else:
        node[last] = value


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A copy of the file dict ``data`` with ``{"controller.k1": 0.5, ...}`` set.

    A key without a section names a controller field (``k1`` means
    ``controller.k1``); indices pick list items (``obstacles.0.radius``).
    """
    out = json.loads(json.dumps(data))
    for key, value in overrides.items():
        path = key if "." in key or key in ScenarioFile.model_fields else f"controller.{key}"
        _set_dotted(out, path, value)
    return out


# --- the scenarios folder ---------------------------------------------------------


# Two folders make the picker: the user's (``directory`` below, default
# :func:`default_scenario_dir`), where every save goes, and the read-only one
# shipped with the package. A user's file with the name of a shipped one
# shadows it: reads take the user's, the listing shows it once, marked.


def default_scenario_dir() -> Path:
    """The user's scenarios folder: ``$QUADAVOID_SCENARIOS``, else ``scenarios/`` in the data folder."""
    return user_scenario_dir()


def _same_folder(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False


def scenario_path(name: str, directory: Path) -> Path:
    """The file of scenario ``name`` in ``directory`` (the name checked first): where a save goes."""
    check_name(name)
    return directory / f"{name}.json"


def scenario_folders(directory: Path | None = None) -> tuple[Path, Path]:
    """The folders files named by a scenario are looked up in, first first: the user's
    (``directory``, default :func:`default_scenario_dir`) and the shipped one."""
    return (directory or default_scenario_dir(), shipped_scenario_dir())


def find_scenario_file(name: str, directory: Path | None = None, field: str = "name") -> Path:
    """The file scenario ``name`` is read from: the user's in ``directory``, else the shipped one.

    Raises:
        InvalidInput: ``name`` is not a valid scenario name (``field`` names it).
        NotFound: Neither folder has it.
    """
    check_name(name, field)
    for folder in scenario_folders(directory):
        path = folder / f"{name}.json"
        if path.is_file():
            return path
    raise NotFound("scenario", name)


def read_json_file(path: Path) -> Any:
    """JSON of a file, with size and syntax errors as InvalidInput."""
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise NotFound("scenario file", str(path)) from exc
    if size > MAX_FILE_BYTES:
        raise InvalidInput(str(path), f"is larger than {MAX_FILE_BYTES} bytes")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InvalidInput(str(path), f"is not valid JSON (line {exc.lineno}: {exc.msg})") from None
    except UnicodeDecodeError:
        raise InvalidInput(str(path), "is not UTF-8 text") from None


def load_scenario(name_or_path: str, directory: Path | None = None) -> Scenario:
    """A scenario by file path, or by name in ``directory`` (default folder).

    For the command line: a name that looks like a path is read as one. Names
    from requests go through :func:`load_named_scenario`.
    """
    directory = directory or default_scenario_dir()
    p = Path(name_or_path)
    if p.suffix == ".json" or os.sep in name_or_path or p.exists():
        if not p.is_file():
            raise NotFound("scenario file", name_or_path)
        return scenario_from_dict(read_json_file(p), p.parent)
    return load_named_scenario(name_or_path, directory)


def load_named_scenario(name: str, directory: Path | None = None) -> Scenario:
    """A scenario by plain name in ``directory`` only (never a path): for names from
    requests and GUIs."""
    return scenario_from_dict(read_json_file(find_scenario_file(name, directory)), directory)


def iter_scenario_files(directory: Path) -> Iterator[Path]:
    if directory.is_dir():
        yield from sorted(directory.glob("*.json"))


def _summary(path: Path, source: str) -> dict[str, Any]:
    try:
        sc = scenario_from_dict(read_json_file(path), path.parent)
        if sc.name != path.stem:
            raise InvalidInput("name", f"is {sc.name!r} but the file is {path.name}")
        return {"name": sc.name, "title": sc.title, "obstacles": len(sc.obstacles), "source": source}
    except (InvalidInput, NotFound) as exc:
        return {"name": path.stem, "title": "", "obstacles": 0, "source": source, "error": str(exc)}


def list_scenarios(directory: Path | None = None) -> list[dict[str, Any]]:
    """Name, title, obstacle count and ``source`` (``"user"`` or ``"shipped"``) of every
    scenario of the user's folder and the shipped one, by name; broken files are listed
    with their ``error``, a user's file that shadows a shipped one with ``"shadows": "shipped"``."""
    directory = directory or default_scenario_dir()
    shipped = shipped_scenario_dir()
    found: dict[str, dict[str, Any]] = {}
    if not _same_folder(directory, shipped):
        for path in iter_scenario_files(directory):
            found[path.stem] = _summary(path, "user")
    for path in iter_scenario_files(shipped):
        if path.stem in found:
            found[path.stem]["shadows"] = "shipped"
        else:
            found[path.stem] = _summary(path, "shipped")
    return [found[name] for name in sorted(found)]


def save_scenario(sc: Scenario, directory: Path | None = None) -> Path:
    """Validate and write ``sc`` as ``<name>.json`` atomically; return the path."""
    directory = directory or default_scenario_dir()
    validate(sc)
    path = scenario_path(sc.name, directory)
    text = json.dumps(scenario_to_dict(sc, full=False), indent=2) + "\n"
    directory.mkdir(parents=True, exist_ok=True)
    write_atomically(path, text.encode("utf-8"))
    return path


_SAVE_TEMP = re.compile(r"\.[A-Za-z0-9][A-Za-z0-9_.-]{0,63}\.[A-Za-z0-9_]{6,16}\.tmp\Z")
"""Names of the temporary files :func:`save_scenario` writes before renaming them."""


def remove_leftover_saves(directory: Path) -> list[Path]:
    """Remove the temporary files of saves that were interrupted (a killed server); returns them."""
    removed: list[Path] = []
    try:
        candidates = list(directory.iterdir())
    except OSError:
        return removed
    for path in candidates:
        if _SAVE_TEMP.match(path.name) and path.is_file() and not path.is_symlink():
            try:
                path.unlink()
                removed.append(path)
            except OSError:
                pass
    return removed


def delete_scenario(name: str, directory: Path | None = None) -> None:
    """Remove the user's scenario ``name`` (NotFound if absent; a shipped one is read-only,
    and comes back in the listing when the user's file that shadowed it goes)."""
    directory = directory or default_scenario_dir()
    path = scenario_path(name, directory)
    if not path.is_file() or _same_folder(directory, shipped_scenario_dir()):
        if (shipped_scenario_dir() / path.name).is_file():
            raise InvalidInput("name", f"{name!r} is a shipped scenario, which cannot be deleted")
        raise NotFound("scenario", name)
    path.unlink()
