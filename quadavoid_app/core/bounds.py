"""The physical bounds of every scenario parameter: one table, its units and its reasons.

:func:`~quadavoid_app.core.scenario.validate` holds every scenario to this
table, so the file loader, the API (runs, saved scenarios, batches, the live
session's edits) and the command line's ``--set`` refuse the same values with
the same words: the field, its range and its unit. The page ``docs/limits.md``
is written from it (``python -m quadavoid_app.core.limits_page``).

The ranges are wide: a 10 g micro drone to a 50 kg heavy lifter, the Moon's
gravity to Jupiter's, gains from barely on to as fast as the physics step can
sample. What they exclude are values no vehicle has and under which the
integration stops meaning anything: a mass of 1e-300 kg, a speed of 1e308 m/s,
a physics step of 1e-300 s. Beside the ranges, :data:`RELATIONS` holds the
rules that tie two parameters together (a loop's gain and the step that
samples it).

Fields are named as scenario files name them: angles in degrees (``_deg``),
while the core's values are in radians.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

__all__ = ["MAX_VEHICLES", "Bound", "BOUNDS", "Relation", "RELATIONS", "bound", "check_bounds", "field_value"]


@dataclass(frozen=True)
class Bound:
    """The range of one parameter."""

    field: str
    """As a scenario file names it: ``section.name`` (degrees in ``_deg`` fields)."""
    unit: str
    """Its unit, as the docs write it ("" for a pure number)."""
    low: float
    high: float
    reason: str
    """Why the range is what it is, in one sentence."""
    low_open: bool = False
    """The low end itself is excluded: (low, high]."""
    high_open: bool = False
    """The high end itself is excluded: [low, high)."""

    def holds(self, value: float) -> bool:
        """``value`` (in the file's unit) is a finite number within the range."""
        if not math.isfinite(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    @property
    def range_text(self) -> str:
        """``(0, 50] kg``: the range in interval notation, with its unit."""
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        unit = f" {self.unit}" if self.unit else ""
        return f"{lo}{self.low:g}, {self.high:g}{hi}{unit}"

    @property
    def message(self) -> str:
        """What an error about this field says."""
        return f"must be a finite number in {self.range_text} ({self.reason})"


MAX_VEHICLES = 256
"""Most vehicles in one scene (``vehicles``): each guidance update of each sees its
neighbours, so a scene's cost grows with the count (core/swarm.py)."""

_SPEED = "multirotors fly below about 30 m/s"
_NOISE = "a standard deviation: not negative; past this the estimate says nothing"
_LOOP = ("a proportional loop; past this it is as fast as the physics step can sample "
         "(see the relation with sim.dt)")

BOUNDS: tuple[Bound, ...] = (
    # --- the start ---------------------------------------------------------------
    Bound("start.speed", "m/s", 0.0, 30.0, _SPEED),
    # --- the vehicle -------------------------------------------------------------
    Bound("vehicle.radius", "m", 0.02, 2.0, "a palm-sized micro drone to a large octocopter, "
          "propellers included", ),
    Bound("vehicle.mass", "kg", 0.01, 50.0, "a 10 g micro drone to a 50 kg heavy-lift multirotor"),
    Bound("vehicle.inertia", "kg m^2", 1e-7, 10.0, "each principal moment, micro drone (1e-5) to "
          "heavy lifter; the three also obey the triangle inequality of a rigid body"),
    Bound("vehicle.gravity", "m/s^2", 1.5, 25.0, "the Moon's 1.62 to Jupiter's 24.8"),
    Bound("vehicle.arm_length", "m", 0.01, 2.0, "centre to rotor of the vehicles above; "
          "within vehicle.radius"),
    Bound("vehicle.thrust_coefficient", "N s^2", 1e-9, 1e-2, "thrust per squared rotor speed, "
          "from micro propellers (3e-8) to large ones"),
    Bound("vehicle.drag_coefficient", "N m s^2", 1e-11, 1e-3, "rotor drag torque per squared "
          "rotor speed, as thrust_coefficient"),
    Bound("vehicle.rotor_inertia", "kg m^2", 1e-10, 1e-2, "a rotor is a small part of the "
          "vehicle: at most 1/100 of its least moment of inertia"),
    Bound("vehicle.rotor_speed_min", "rad/s", 0.0, 10_000.0, "rotors do not reverse; below the "
          "hover speed"),
    Bound("vehicle.rotor_speed_max", "rad/s", 10.0, 10_000.0, "about 95,000 rpm, beyond any "
          "motor; above 1.2 x the hover speed"),
    Bound("vehicle.max_tilt_deg", "deg", 1.0, 60.0, "at 60 deg the rotors' lift is half their "
          "thrust", high_open=True),
    Bound("vehicle.air_drag", "kg/m", 0.0, 10.0, "0.5 rho C_D A per world axis; 10 kg/m is a "
          "16 m^2 flat plate, far beyond any multirotor's frame"),
    # --- the world and what the guidance knows of it (core/wind.py, guidance/estimate.py)
    Bound("environment.wind.velocity", "m/s", -60.0, 60.0, "each component; 60 m/s is a "
          "hurricane's, beyond any multirotor's flight envelope"),
    Bound("environment.wind.seed", "", 0.0, 4294967295.0, "an unsigned 32-bit integer"),
    Bound("perception.seed", "", 0.0, 4294967295.0, "an unsigned 32-bit integer"),
    Bound("perception.position_noise", "m", 0.0, 100.0, _NOISE),
    Bound("perception.velocity_noise", "m/s", 0.0, 30.0, _NOISE),
    Bound("perception.obstacle_noise", "m", 0.0, 100.0, _NOISE),
    Bound("perception.obstacle_bias", "m", -100.0, 100.0, "each component; beyond 100 m the "
          "estimate is of another place"),
    Bound("perception.radius_noise", "m", 0.0, 10.0, _NOISE),
    Bound("perception.radius_bias", "m", -10.0, 10.0, "beyond the largest obstacle radius "
          "accepted"),
    Bound("perception.obstacle_velocity_noise", "m/s", 0.0, 100.0, _NOISE),
    Bound("perception.obstacle_velocity_bias", "m/s", -100.0, 100.0, "each component; the "
          "fastest obstacle accepted"),
    Bound("perception.latency", "s", 0.0, 10.0, "ten seconds late, the world the guidance "
          "sees is another one"),
    Bound("perception.rate", "Hz", 0.0, 100_000.0, "obstacle frames per second; 0: a frame "
          "at every guidance update"),
    Bound("perception.miss_probability", "", 0.0, 1.0, "a probability"),
    # --- the guidance ------------------------------------------------------------
    Bound("controller.k1", "1/s", 0.0, 10.0, "speed gain of eq. 24 (paper 0.3); its speed is "
          "capped at max_speed anyway", low_open=True),
    Bound("controller.k2", "1/s", 0.0, 10.0, "heading gain of eq. 25 (paper 0.4); its rate is "
          "capped at max_yaw_rate anyway", low_open=True),
    Bound("controller.d_detect", "m", 0.0, 200.0, "sensing range; long-range lidars see about "
          "200 m", low_open=True),
    Bound("controller.d_active", "m", 0.0, 200.0, "activation range, within d_detect",
          low_open=True),
    Bound("controller.cruise_speed", "m/s", 0.0, 30.0, _SPEED + "; within max_speed",
          low_open=True),
    Bound("controller.max_speed", "m/s", 0.0, 30.0, _SPEED, low_open=True),
    Bound("controller.max_yaw_rate_deg", "deg/s", 0.0, 1000.0, "racing drones yaw at up to "
          "about 1000 deg/s", low_open=True),
    Bound("controller.radius_min", "m", 0.0, 100.0, "smallest obstacle radius of eq. 28; "
          "within radius_max", low_open=True),
    Bound("controller.radius_max", "m", 0.0, 100.0, "largest obstacle radius of eq. 29; "
          "a sphere 200 m across is a hill", low_open=True),
    Bound("controller.completion_margin_deg", "deg", 0.0, 45.0, "with no margin alpha only "
          "tends to beta and never leaves the cone; past 45 deg it is no longer its edge",
          low_open=True, high_open=True),
    Bound("controller.guard_margin_deg", "deg", 0.0, 45.0, "past 45 deg the approach heading "
          "is no longer near the cone's edge", high_open=True),
    Bound("controller.max_accel", "m/s^2", 0.0, 50.0, "about 5 g", low_open=True),
    Bound("controller.barrier_rate", "1/s", 0.0, 100.0, "the speed towards a sphere is held "
          "below barrier_rate x clearance; 100/s is no barrier at all", low_open=True),
    Bound("controller.kp_heading", "1/s", 0.0, 100.0, "heading gain of eq. 43; its rate is "
          "capped at max_yaw_rate anyway", low_open=True),
    Bound("controller.stop_radius", "m", 0.0, 100.0, "the approach slows within this distance "
          "of T", low_open=True),
    Bound("controller.arrive_radius", "m", 0.0, 10.0, "arrived within this distance of T",
          low_open=True),
    Bound("controller.arrive_speed", "m/s", 0.0, 10.0, "arrived below this speed",
          low_open=True),
    Bound("controller.stuck_window", "s", 0.0, 3600.0, "the stuck rule's time scale, at most "
          "the longest flight", low_open=True),
    Bound("controller.stuck_progress", "m", 0.0, 1000.0, "least progress towards T that "
          "counts", low_open=True),
    Bound("controller.apf_repulsion", "m^3/s", 0.0, 1000.0, "FIRAS repulsion; at 1000 it "
          "repels at 30 m/s from 6 m", low_open=True),
    Bound("controller.vo_horizon", "s", 0.0, 600.0, "velocity-obstacle horizon; ten minutes "
          "ahead is beyond any encounter", low_open=True),
    Bound("controller.vo_margin", "m", 0.0, 200.0, "widening of the VO circles; within "
          "d_detect"),
    Bound("controller.relative_min_speed", "m/s", 0.0, 30.0, _SPEED),
    Bound("controller.relative_clearance", "m", 0.0, 10.0, "clearance kept from a moving "
          "obstacle by the relative law"),
    Bound("controller.stuck_radius", "m", 0.0, 1000.0, "a place counts as revisited within "
          "this distance", low_open=True),
    Bound("controller.follow_clearance", "m", 0.0, 20.0, "clearance the escape's way keeps "
          "from the boundary", low_open=True),
    # --- the inner loop ----------------------------------------------------------
    Bound("inner.kp_velocity", "1/s", 0.0, 100.0, _LOOP, low_open=True),
    Bound("inner.ki_velocity", "1/s^2", 0.0, 100.0, "integral of the velocity error; "
          "0 turns it off"),
    Bound("inner.kp_attitude", "1/s", 0.0, 1000.0, _LOOP, low_open=True),
    Bound("inner.kp_rate", "1/s", 0.0, 5000.0, _LOOP, low_open=True),
    Bound("inner.kp_yaw", "1/s", 0.0, 1000.0, _LOOP, low_open=True),
    Bound("inner.kp_yaw_rate", "1/s", 0.0, 5000.0, _LOOP, low_open=True),
    Bound("inner.kp_altitude", "1/s", 0.0, 100.0, _LOOP, low_open=True),
    Bound("inner.kp_climb", "1/s", 0.0, 1000.0, _LOOP, low_open=True),
    Bound("inner.ki_climb", "1/s^2", 0.0, 1000.0, "integral of the climb-rate error; "
          "0 turns it off"),
    Bound("inner.max_climb_rate", "m/s", 0.0, 30.0, _SPEED, low_open=True),
    Bound("inner.max_yaw_torque", "N m", 0.0, 100.0, "yaw torque asked of the rotors; "
          "a heavy lifter's is a few N m", low_open=True),
    # --- the simulation ----------------------------------------------------------
    Bound("sim.dt", "s", 1e-5, 0.01, "RK4 physics step, 100 kHz to 100 Hz; coarser, the attitude "
          "loops (tens of rad/s) are not resolved"),
    Bound("sim.duration", "s", 0.1, 3600.0, "at least a few control periods, at most an hour"),
    Bound("sim.control_rate", "Hz", 1.0, 100_000.0, "guidance updates; at most one per "
          "physics step (1/dt)"),
    Bound("sim.log_rate", "Hz", 0.01, 1000.0, "trajectory samples; at most one per physics "
          "step (1/dt)"),
)
"""Every bounded parameter, in file order."""

_BY_FIELD = {b.field: b for b in BOUNDS}


def bound(field: str) -> Bound:
    """The bound of ``field`` (``vehicle.mass``); KeyError if it has none."""
    return _BY_FIELD[field]


def field_value(sc: Any, field: str) -> Any:
    """The value of a bounded field in ``sc`` (a core Scenario), in the file's unit."""
    *sections, name = field.split(".")
    if sections == ["start"]:
        return sc.start_speed
    obj = sc
    for section in sections:
        obj = getattr(obj, section)
    if name.endswith("_deg"):
        return round(math.degrees(getattr(obj, name.removesuffix("_deg"))), 10)
    return getattr(obj, name)


def _values(sc: Any, b: Bound) -> Iterator[tuple[str, float]]:
    value = field_value(sc, b.field)
    if isinstance(value, tuple):
        for i, v in enumerate(value):
            yield f"{b.field}[{i}]", v
    else:
        yield b.field, value


@dataclass(frozen=True)
class Relation:
    """A rule that ties parameters together."""

    field: str
    """The field an error names."""
    rule: str
    """The rule, as the docs and the error write it."""
    reason: str
    holds: Callable[[Any], bool]
    """Whether a scenario (whose fields are each within their range) keeps the rule."""

    @property
    def message(self) -> str:
        return f"{self.rule} ({self.reason})"


_INNER_GAINS = ("kp_velocity", "kp_attitude", "kp_rate", "kp_yaw", "kp_yaw_rate",
                "kp_altitude", "kp_climb")
_MAX_GAIN_STEP = 0.5
"""Largest gain x dt of a loop of the inner loop (see RELATIONS)."""


def _triangle(sc: Any) -> bool:
    ix, iy, iz = sc.vehicle.inertia
    return ix <= iy + iz and iy <= ix + iz and iz <= ix + iy


def _hover(sc: Any) -> float:
    v = sc.vehicle
    return math.sqrt(v.mass * v.gravity / (4.0 * v.thrust_coefficient))


RELATIONS: tuple[Relation, ...] = (
    Relation("vehicle.inertia", "each principal moment must be at most the sum of the other two",
             "true of every rigid body; without it the Euler equations spin up", _triangle),
    Relation("vehicle.arm_length", "must not exceed vehicle.radius",
             "the rotors sit within the vehicle's radius",
             lambda sc: sc.vehicle.arm_length <= sc.vehicle.radius),
    Relation("vehicle.rotor_inertia", "must be at most 1/100 of the least of vehicle.inertia",
             "a rotor is a small part of the vehicle; its gyroscopic torque would swamp the body",
             lambda sc: sc.vehicle.rotor_inertia <= 0.01 * min(sc.vehicle.inertia)),
    Relation("vehicle.rotor_speed_min", "must be below the hover rotor speed",
             "the rotors must be able to let the vehicle sink",
             lambda sc: sc.vehicle.rotor_speed_min < _hover(sc)),
    Relation("vehicle.rotor_speed_max", "must exceed 1.2 x the hover rotor speed "
             "sqrt(mass g / (4 thrust_coefficient))", "to leave authority for control",
             lambda sc: sc.vehicle.rotor_speed_max > 1.2 * _hover(sc)),
    Relation("controller.d_active", "must not exceed controller.d_detect",
             "an obstacle is activated only once detected",
             lambda sc: sc.controller.d_active <= sc.controller.d_detect),
    Relation("controller.radius_min", "must not exceed controller.radius_max", "eqs. 28-29",
             lambda sc: sc.controller.radius_min <= sc.controller.radius_max),
    Relation("controller.cruise_speed", "must not exceed controller.max_speed",
             "the cruise speed is a set point within the largest",
             lambda sc: sc.controller.cruise_speed <= sc.controller.max_speed),
    Relation("controller.vo_margin", "must not exceed controller.d_detect",
             "widened past what the vehicle senses, every obstacle would be met already inside",
             lambda sc: sc.controller.vo_margin <= sc.controller.d_detect),
    Relation("inner", f"each proportional gain (kp_*) x sim.dt must be at most {_MAX_GAIN_STEP:g}",
             "the inner loop is sampled every physics step, and a sampled loop that corrects "
             "more than its error per step diverges (at 2); 0.5 keeps it damped",
             lambda sc: max(getattr(sc.inner, g) for g in _INNER_GAINS) * sc.sim.dt
             <= _MAX_GAIN_STEP),
    Relation("sim.control_rate", "must be at most 1/sim.dt",
             "the guidance updates between physics steps",
             lambda sc: sc.sim.control_rate <= 1.0 / sc.sim.dt * (1 + 1e-9)),
    Relation("sim.log_rate", "must be at most 1/sim.dt", "a sample is logged at a physics step",
             lambda sc: sc.sim.log_rate <= 1.0 / sc.sim.dt * (1 + 1e-9)),
)
"""The rules between parameters, checked once every field is within its range."""


def check_bounds(sc: Any) -> tuple[str, str] | None:
    """The first field of ``sc`` (a core Scenario) out of :data:`BOUNDS` or breaking a
    :data:`RELATIONS` rule, as (field, message); None when all hold."""
    for b in BOUNDS:
        for field, value in _values(sc, b):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not b.holds(value):
                return field, f"{b.message}; got {value!r}"
    for r in RELATIONS:
        if not r.holds(sc):
            field = r.field
            if field == "inner":
                field = "inner." + max(_INNER_GAINS, key=lambda g: getattr(sc.inner, g))
            return field, r.message
    return None
