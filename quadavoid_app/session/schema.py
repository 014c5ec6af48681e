"""The live session's one schema: its state as read and served, and its edits.

The session builds :class:`SessionPublic` (in its own units: radians, tuples); the
viewer reads it as it is, the link between processes pickles it, and the API serves
its JSON form (:meth:`SessionPublic.to_dict`: angles in degrees in ``x_deg`` fields,
non-finite numbers as null). Each field is declared here once, with its JSON name,
type and unit, so the API's OpenAPI document describes exactly what is sent.

The edits are named as in the FastAPI template: a base model and ``XCreate`` /
``XUpdate`` models derived from it. :class:`ControllerUpdate` is the scenario file's
controller section with every field optional, so a parameter added to the file can
be changed live without being written again here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PlainSerializer,
    PlainValidator,
    computed_field,
    create_model,
    model_validator,
)

from ..core import Event
from ..scenario_io import ControllerModel, Num

__all__ = [
    "EventPublic", "ObstacleStatePublic", "GhostPublic", "VehiclePublic", "SessionPublic",
    "ControllerUpdate", "ObstacleBase", "ObstacleCreate", "ObstacleUpdate", "ObstaclePublic",
    "TargetUpdate", "GhostUpdate", "VehicleCreate", "VehicleUpdate", "VehicleSelect",
    "Vec3", "Point", "Mode", "OutcomeName", "ObstacleStateName", "ShapeName",
]


Vec3 = tuple[Num, Num, Num]
"""A point [m] in a request: three numbers (never a bool or a string), as in a scenario file."""


# --- how the state's values are written in JSON --------------------------------------


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _degrees(x: float) -> float | None:
    return math.degrees(x) if math.isfinite(x) else None


def _rounded(x: float) -> float:
    return round(x, 4)


def _listed(v: Iterable[Any]) -> list[Any]:
    return list(v)


def _events(events: Iterable[Event]) -> list[dict[str, Any]]:
    return [e.to_dict() for e in events]


Point = Annotated[tuple[float, float, float], PlainSerializer(_listed, return_type=list[float])]
"""A point or vector (x, y, z) [m or m/s]: a list in JSON."""
Quat = Annotated[tuple[float, float, float, float], PlainSerializer(_listed, return_type=list[float])]
"""A unit quaternion (w, x, y, z)."""
Finite = Annotated[float, PlainSerializer(_finite, return_type=float | None)]
"""A number that may be undefined (inf, NaN): null in JSON."""
Angle = Annotated[float, PlainSerializer(_degrees, return_type=float | None)]
"""An angle or angular rate [rad, rad/s]: degrees in JSON (an ``x_deg`` field), null if undefined."""
Degrees = Annotated[float, PlainSerializer(math.degrees, return_type=float)]
"""An angular rate that is always defined [rad/s]: degrees in JSON."""
Time = Annotated[float, PlainSerializer(_rounded, return_type=float)]
"""A simulated time [s], rounded to 0.1 ms in JSON."""
class EventPublic(BaseModel):
    """An event of the guidance; fields that do not apply are absent."""

    model_config = ConfigDict(extra="allow", ser_json_inf_nan="null")

    t: float = Field(description="Simulated time [s].")
    type: Literal["detect", "activate", "leave_cone", "complete", "arrive", "collision", "stuck",
                  "follow", "leave_follow"]
    obstacle: str | None = None
    side: Literal["left", "right"] | None = None
    distance: float | None = Field(None, description="Dt [m] (detect, activate), clearance (collision).")
    alpha_deg: float | None = Field(None, description="alpha [deg] (leave_cone, complete).")
    reason: Literal["at rest", "recurring", "no progress"] | None = Field(
        None, description="Why the run is stuck (stuck).")


def _event_tuple(v: Any) -> tuple[Event, ...]:
    events = tuple(v)
    if not all(isinstance(e, Event) for e in events):
        raise ValueError("must be Events")
    return events


Events = Annotated[tuple[Event, ...], PlainValidator(_event_tuple),
                   PlainSerializer(_events, return_type=list[EventPublic])]
"""The guidance's events (the core's :class:`~quadavoid_app.core.Event`, made by the kernel's
readout and not checked again here), in JSON as a run's result lists them: described as
:class:`EventPublic` (the dicts leave absent fields out, which is why the state is dumped
with ``warnings=False``: pydantic warns that they are dicts, not EventPublic objects)."""
Mode = Literal["cruise", "avoid", "coast", "approach", "arrived", "follow"]
OutcomeName = Literal["arrived", "collided", "stuck", "timeout"]
ObstacleStateName = Literal["unseen", "detected", "threat", "tracked", "cleared"]
ShapeName = Literal["sphere", "cylinder", "mesh"]


def _deg_field(alias: str, **kw: Any) -> Any:
    """A field in radians here that JSON names ``alias`` (in degrees)."""
    return Field(serialization_alias=alias, title=alias.replace("_", " ").title(), **kw)


# --- the state ------------------------------------------------------------------------


class _State(BaseModel):
    """What the session builds: every field given (an unknown one is an error), frozen.

    Clients are told that more fields may come (``additionalProperties``)."""

    model_config = ConfigDict(frozen=True, extra="forbid", ser_json_inf_nan="null",
                              json_schema_extra={"additionalProperties": True})

    def to_dict(self) -> dict[str, Any]:
        """The JSON form served by the API (angles in degrees)."""
        return self.model_dump(mode="json", by_alias=True, warnings=False)

    def to_json(self) -> bytes:
        """:meth:`to_dict` as JSON text."""
        return self.model_dump_json(by_alias=True, warnings=False).encode()


class ObstacleStatePublic(_State):
    # one obstacle and what the guidance made of it at its last update

    id: str
    position: Point
    """Centre in [m]."""
    radius: float
    """R_ob in [m]."""
    boundary_radius: float
    """R = R_mc + R_ob in [m]."""
    distance: Finite
    """Dt in [m]."""
    bearing: Angle = _deg_field("bearing_deg")
    """psi_mo, bearing from the vehicle in [rad]."""
    alpha: Angle = _deg_field("alpha_deg")
    """psi_m - psi_mo in [rad]."""
    beta: Angle = _deg_field("beta_deg")
    """Cone half-angle asin(R/Dt) in [rad] (pi/2 inside the sphere)."""
    state: ObstacleStateName
    group: int
    """Index of its merged-cone group, -1 when not detected."""
    colliding: bool
    """The vehicle is inside its boundary (measured in 3D)."""
    shape: ShapeName = Field("sphere", description="sphere, cylinder or mesh.")
    sections: Annotated[tuple[tuple[float, float, float], ...], PlainSerializer(
        lambda s: [list(c) for c in s], return_type=list[list[float]])] = Field(
        (), description="The circles [x, y, radius] [m] the guidance sees of it at the vehicle's "
                        "altitude: its section by that plane; none when the plane misses it.")


class GhostPublic(_State):
    """The ghost: a second vehicle flying another law through the same scene at the same time."""

    law: str = Field(description="The law it flies.")
    position: Point
    """[m]."""
    velocity: Point
    """[m/s]."""
    quat_wxyz: Quat
    mode: Mode
    outcome: OutcomeName | None
    end_t: float | None = Field(description="Time of its outcome [s]; null while it flies.")
    speed: float
    """Horizontal speed in [m/s]."""
    yaw_rate: Degrees = _deg_field("yaw_rate_deg")
    """Measured yaw rate in [rad/s]."""
    clearance: Finite
    """Least Dt - R now in [m]."""
    min_clearance: Finite
    """Least Dt - R so far in [m]."""
    events: Events


class VehiclePublic(_State):
    """One vehicle of a scene of several, as it flies now."""

    id: str = Field(description="The vehicle's id in the scene.")
    law: str = Field(description="The law it flies.")
    position: Point
    """[m]."""
    velocity: Point
    """[m/s]."""
    quat_wxyz: Quat
    mode: Mode
    outcome: OutcomeName | None
    end_t: float | None = Field(description="Time of its outcome [s]; null while it flies.")
    speed: float
    """Horizontal speed in [m/s]."""
    clearance: Finite
    """Least Dt - R now in [m] (the scene's obstacles and the other vehicles)."""
    min_clearance: Finite
    """Least Dt - R so far in [m]."""
    start: Point
    """Where it started [m]."""
    target: Point
    """Where it flies to [m]."""
    focus: str | None = Field(description="The obstacle or vehicle its guidance looks at.")


class SessionPublic(_State):
    """A snapshot of the live session (angles in degrees)."""

    scenario: str
    version: int = Field(description="Bumped by every edit, load and reset.")
    t: Time = Field(description="Simulated time [s].")
    playing: bool
    time_scale: float
    mode: Mode
    outcome: str | None
    position: Point
    velocity: Point
    euler: Annotated[tuple[float, float, float], PlainSerializer(
        lambda e: [math.degrees(a) for a in e], return_type=list[float])] = Field(
        serialization_alias="attitude_deg", title="Attitude Deg", description="roll, pitch, yaw [deg].")
    """(roll, pitch, yaw) in [rad]."""
    quat_wxyz: Quat
    speed: float
    """Horizontal speed in [m/s]."""
    yaw_rate: Degrees = _deg_field("yaw_rate_deg")
    """Measured yaw rate in [rad/s]."""
    heading: Angle = _deg_field("heading_deg")
    """psi_m used by the guidance in [rad]."""
    omega_cmd: Angle = _deg_field("omega_cmd_deg", description="Heading-rate set point [deg/s]; null "
                                                               "before the guidance has set one.")
    """Heading-rate set point in [rad/s]."""
    speed_cmd: Finite = Field(description="Speed set point [m/s]; null before the guidance has set one.")
    tracked: str | None
    """Obstacle tracked by the guidance (avoid, coast)."""
    side: str | None
    focus: str | None
    """Obstacle the readouts alpha, beta, e, distance refer to."""
    alpha: Angle = _deg_field("alpha_deg")
    beta: Angle = _deg_field("beta_deg")
    """Signed: beta+ (left) or beta- (right) in [rad]."""
    e: Angle = _deg_field("e_deg")
    distance: Finite
    clearance: Finite
    """Least Dt - R now in [m]."""
    min_clearance: Finite
    start: Point
    target: Point
    d_detect: float
    d_active: float
    obstacles: tuple[ObstacleStatePublic, ...]
    events: Events
    rotor_speeds: Quat
    epoch: int = Field(description="Bumped by load and reset only: the flight started afresh.")
    seq: int = Field(description="Increases with every snapshot; the larger is the newer.")
    warnings: tuple[str, ...] = Field(description="Gain bounds of eqs. 30-32 the current gains break.")
    law: str = Field(description="The law the vehicle flies (controller.law).")
    end_t: float | None = Field(description="Time of the vehicle's outcome [s]; null while it flies.")
    ghost: GhostPublic | None = Field(description="The second vehicle flying another law; null: none.")
    ended: bool = Field(description="The flight has ended: the vehicle, and the ghost if one flies, "
                                    "has its outcome.")
    warming: bool = Field(description="The kernel is still being compiled (or loaded from the cache) "
                                      "at the server's start: the flight does not advance yet; Play "
                                      "takes effect, and a step is done, once it is ready.")
    title: str = Field(description="The scenario's title.")
    cursor: Annotated[float | None, PlainSerializer(lambda c: None if c is None else round(c, 4),
                                                    return_type=float | None)] = Field(
        description="The scrubbed time asked for [s], or null: the present. `t` is then the time of "
                    "the frame shown, the latest at or before it.")
    live_t: Time = Field(description="The present: simulated time of the flight, whatever is shown [s].")
    history_start: Time = Field(description="Earliest time the timeline still holds [s].")
    replay: str | None = Field(description="The stored run replayed (read-only), if any.")
    can_undo: bool = Field(description="An edit can be taken back.")
    can_redo: bool = Field(description="An undone edit can be made again.")
    vehicle: str | None = Field(None, description="In a scene of several vehicles, the selected one: "
                                "the pose, guidance, obstacles and events above are its own; null "
                                "in a scene of one.")
    vehicles: tuple[VehiclePublic, ...] = Field(
        (), description="Every vehicle of a scene of several, in the scene's order; empty in a scene "
                        "of one.")
    neighbours: tuple[ObstacleStatePublic, ...] = Field(
        (), description="The other vehicles as the selected one's guidance saw them at its last "
                        "update (each a sphere of their radius, named by its id, moving as it does).")

    @computed_field(description="A replay: edits are refused.")  # type: ignore[prop-decorator]
    @property
    def read_only(self) -> bool:
        return self.replay is not None

    def obstacle(self, obstacle_id: str) -> ObstacleStatePublic:
        for ob in self.obstacles:
            if ob.id == obstacle_id:
                return ob
        raise KeyError(obstacle_id)


# --- the edits ------------------------------------------------------------------------


class _Request(BaseModel):
    """What a client sends: unknown fields and NaN/inf are errors."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


def _optional(model: type[BaseModel], name: str, base: type[BaseModel], doc: str) -> Any:
    """``model`` with every field optional (None: unchanged), on ``base``: the same types and
    checks (a strict number stays strict), no defaults."""
    fields: dict[str, Any] = {}
    for field_name, info in model.model_fields.items():
        typ: Any = Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation
        fields[field_name] = (typ | None, Field(None, description=info.description))
    return create_model(name, __base__=base, __doc__=doc, __module__=__name__, **fields)


class _ControllerUpdate(_Request):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False,
                              json_schema_extra={"examples": [{"k1": 0.4, "d_active": 5.0}]})

    def changes(self) -> dict[str, Any]:
        """The fields given, as :class:`~quadavoid_app.core.ControllerParams` takes them
        (``x_deg`` in degrees becomes ``x`` in radians)."""
        out: dict[str, Any] = {}
        for name, value in self.model_dump(exclude_none=True).items():
            if name.endswith("_deg"):
                out[name.removesuffix("_deg")] = math.radians(value)
            else:
                out[name] = value
        return out

    @staticmethod
    def field_name(param: str) -> str:
        """The field of this body that sets ControllerParams' ``param`` (for an error)."""
        deg = f"{param}_deg"
        return deg if deg in ControllerModel.model_fields else param


if TYPE_CHECKING:
    ControllerUpdate = _ControllerUpdate
else:
    ControllerUpdate = _optional(
        ControllerModel, "ControllerUpdate", _ControllerUpdate,
        "Controller parameters to change, in file units (degrees); others keep their values.")


class ObstacleBase(_Request):
    position: Vec3 = Field(description="Centre [m].", examples=[[8, 15, 10]])
    radius: Num = Field(description="R_ob [m].", examples=[2.0])


class ObstacleCreate(ObstacleBase):
    """A new obstacle; without an id it gets the next free ``O<n>``."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False,
                              json_schema_extra={"examples": [{"position": [20, 18, 10], "radius": 1.5}]})

    id: str | None = Field(None, examples=["O2"])


class _SomeOf(_Request):
    """An update: one of its fields given at least (the others None: unchanged)."""

    @model_validator(mode="after")
    def _something(self) -> _SomeOf:
        names = list(type(self).model_fields)
        if all(getattr(self, name) is None for name in names):
            raise ValueError("give " + " and/or ".join(f"'{name}'" for name in names))
        return self


class ObstacleUpdate(_SomeOf):
    """Move and/or resize an obstacle."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False,
                              json_schema_extra={"examples": [{"position": [9, 15, 10]},
                                                              {"position": [9, 15, 10], "radius": 2.5}]})

    position: Vec3 | None = Field(None, description="New centre [m].")
    radius: Num | None = Field(None, description="New R_ob [m].")


class ObstaclePublic(BaseModel):
    model_config = ConfigDict(extra="allow", ser_json_inf_nan="null")

    id: str
    position: list[float]
    radius: float


class TargetUpdate(_Request):
    position: Vec3 = Field(description="New target T [m]; its z is the altitude held.",
                           examples=[[12, 22, 10]])
    vehicle: str | None = Field(None, description="In a scene of several vehicles, whose target: "
                                "by default the selected vehicle's.")


class GhostUpdate(_Request):
    """The ghost: a second vehicle flying another law through the same scene at the same time."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{"law": "vo"}, {"law": None}]})

    law: str | None = Field(description="thanh2018, thanh2018-relative, apf or vo; null: no ghost.")


class VehicleCreate(_Request):
    """A new vehicle of the scene; without an id it gets the next free ``V<n>``. The flight
    starts afresh with it (paused)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, json_schema_extra={
        "examples": [{"start": [0, 0, 10], "target": [20, 20, 10]}]})

    id: str | None = Field(None, examples=["V3"])
    start: Vec3 = Field(description="Start position [m].")
    target: Vec3 = Field(description="Target [m]; its z is the altitude held.")


class VehicleUpdate(_SomeOf):
    """Move a vehicle's start (the flight starts afresh, paused) and/or its target (flown to
    from where the vehicle is)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, json_schema_extra={
        "examples": [{"target": [12, 22, 10]}, {"start": [0, 2, 10]}]})

    start: Vec3 | None = Field(None, description="New start [m].")
    target: Vec3 | None = Field(None, description="New target [m].")


class VehicleSelect(_Request):
    """Which vehicle's guidance the state reads out (its cones, focus and events)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{"vehicle": "V02"}]})

    vehicle: str = Field(description="The vehicle's id.")
