"""Safety family: the vehicle changes altitude on its way to the target.

Three variants, each ``n`` seeded cases per law, start and target 5-15 m apart in
the plane and 2-8 m apart in altitude, the vehicle starting at 2 m/s towards the
target (a scenario's default):

- ``sphere-climb``: one sphere (R 0.5-2.5 m) centred on the straight line from
  start to target, at 10-90 % of the way, pushed off it by up to its radius;
- ``cylinder-top``: one cylinder standing on the ground (R 0.5-2.5 m) at 20-80 % of
  the way, its top within 1 m of the altitude the straight line has there;
- ``field-3d``: 3-10 spheres and cylinders of every size drawn in the box around
  start and target.

Every case keeps its start clear of every obstacle by more than the stopping
distance from the start speed, and its target clear by 0.5 m (then a way around
exists: the fields are sparse and nothing encloses the target; ``field-3d`` cases
whose target lies below a cylinder's top within its footprint are drawn again).
Columns beyond the shared ones: ``min_clearance_m`` (the least over the cases)
and ``arrived_pct``.

    .venv/bin/python -m benchmarks.safety.altitude [--n 200] [--seed 0] [--laws thanh2018]
"""

from __future__ import annotations

import math
import random
from typing import Any

from quadavoid_app.core import Obstacle, Scenario, validate
from quadavoid_app.core.params import ControllerParams, InnerLoopGains, SimParams, VehicleParams
from quadavoid_app.core.sections import clearance

from . import fly, standalone, tally

__all__ = ["run", "stopping_distance", "VARIANTS"]

FAMILY = "altitude"
VARIANTS = ("sphere-climb", "cylinder-top", "field-3d")
START_SPEED = 2.0
"""The start speed [m/s] (a scenario's default), along the bearing to the target."""
TARGET_CLEAR = 0.5
"""Every target is this far clear of every obstacle [m]."""
DURATION = 90.0
"""Each case's time limit [s]."""


def stopping_distance(v: float) -> float:
    """The distance [m] the vehicle needs to stop from v [m/s]: the model's measured
    one where the core has it, else the larger of the velocity loop's first-order stop
    v / kp_velocity and the ballistic stop at the tilt limit v^2 / (2 g tan(tilt))
    (0.8 m from 2 m/s at the default gains)."""
    try:
        from quadavoid_app.core.guidance.safety import stopping_distance as measured

        return float(measured(v))
    except (ImportError, TypeError):
        veh = VehicleParams()
        return max(v / InnerLoopGains().kp_velocity, v * v / (2.0 * veh.gravity * math.tan(veh.max_tilt)))


def _rows(obstacles: list[Obstacle]) -> list:
    return [row for ob in obstacles for row in ob.rows()]


def _endpoints(rng: random.Random) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    d = rng.uniform(5.0, 15.0)
    psi = rng.uniform(-math.pi, math.pi)
    z0 = rng.uniform(1.0, 10.0)
    dz = rng.uniform(2.0, 8.0) * rng.choice((-1.0, 1.0))
    if z0 + dz < 1.0:
        dz = -dz
    start = (0.0, 0.0, z0)
    target = (d * math.cos(psi), d * math.sin(psi), z0 + dz)
    return start, target


def _sphere_climb(rng: random.Random, k: int) -> list[Obstacle]:
    start, target = _endpoints(rng)
    f = rng.uniform(0.1, 0.9)
    r = rng.uniform(0.5, 2.5)
    c = [s + f * (t - s) for s, t in zip(start, target, strict=True)]
    # off the line by up to its radius, in a random direction
    a, b = rng.uniform(-math.pi, math.pi), rng.uniform(-0.5 * math.pi, 0.5 * math.pi)
    off = rng.uniform(0.0, r)
    c = [c[0] + off * math.cos(a) * math.cos(b), c[1] + off * math.sin(a) * math.cos(b),
         c[2] + off * math.sin(b)]
    return [start, target, Obstacle("O1", (c[0], c[1], c[2]), r)]  # type: ignore[list-item]


def _cylinder_top(rng: random.Random, k: int) -> list[Obstacle]:
    start, target = _endpoints(rng)
    f = rng.uniform(0.2, 0.8)
    r = rng.uniform(0.5, 2.5)
    x = start[0] + f * (target[0] - start[0])
    y = start[1] + f * (target[1] - start[1])
    z_line = start[2] + f * (target[2] - start[2])
    top = max(0.3, z_line + rng.uniform(-1.0, 1.0))
    return [start, target, Obstacle("O1", (x, y, 0.0), r, shape="cylinder", height=top)]  # type: ignore[list-item]


def _field_3d(rng: random.Random, k: int) -> list[Obstacle]:
    start, target = _endpoints(rng)
    lo = [min(s, t) - 3.0 for s, t in zip(start, target, strict=True)]
    hi = [max(s, t) + 3.0 for s, t in zip(start, target, strict=True)]
    obs: list[Obstacle] = []
    for j in range(rng.randint(3, 10)):
        r = rng.uniform(0.3, 2.0)
        x, y = rng.uniform(lo[0], hi[0]), rng.uniform(lo[1], hi[1])
        if rng.random() < 0.6:
            obs.append(Obstacle(f"O{j + 1}", (x, y, rng.uniform(max(0.0, lo[2]), hi[2])), r))
        else:
            obs.append(Obstacle(f"O{j + 1}", (x, y, 0.0), r, shape="cylinder",
                                height=rng.uniform(0.5, hi[2])))
    return [start, target, *obs]  # type: ignore[list-item]


DRAW = {"sphere-climb": _sphere_climb, "cylinder-top": _cylinder_top, "field-3d": _field_3d}


def _admissible(start, target, obs: list[Obstacle], r_mc: float) -> bool:
    rows = _rows(obs)
    if clearance(rows, start, r_mc) <= stopping_distance(START_SPEED):
        return False
    if clearance(rows, target, r_mc) <= TARGET_CLEAR:
        return False
    for ob in obs:  # a target under a cylinder's top, within its footprint, is walled in
        if ob.shape == "cylinder" and math.hypot(target[0] - ob.position[0], target[1] - ob.position[1]) \
                < ob.radius + r_mc and target[2] < ob.position[2] + ob.height:
            return False
    return True


def cases(variant: str, n: int, seed: int, law: str) -> list[Scenario]:
    """``n`` admissible scenarios of ``variant``, drawn from ``seed`` (the same for every law)."""
    rng = random.Random(f"{FAMILY}-{variant}-{seed}")
    r_mc = VehicleParams().radius
    out: list[Scenario] = []
    while len(out) < n:
        start, target, *obs = DRAW[variant](rng, len(out))
        if not _admissible(start, target, obs, r_mc):
            continue
        out.append(validate(Scenario(
            name=f"{variant}-{len(out)}", start=start, target=target, obstacles=tuple(obs),
            start_speed=START_SPEED, controller=ControllerParams(law=law),
            sim=SimParams(duration=DURATION))))
    return out


def run(n: int, seed: int, laws: list[str]) -> list[dict[str, Any]]:
    """One row per variant and law (see the module's docstring)."""
    rows: list[dict[str, Any]] = []
    for variant in VARIANTS:
        for law in laws:
            got = fly(cases(variant, n, seed, law))
            arrived = sum(1 for r in got if r.get("outcome") == "arrived")
            least = min((r["min_clearance"] for r in got if r.get("min_clearance") is not None),
                        default=math.inf)
            rows.append(tally(FAMILY, variant, law, got, arrived_pct=round(100.0 * arrived / len(got), 1),
                              min_clearance_m=round(least, 4)))
    return rows


if __name__ == "__main__":
    standalone(run, __doc__)
