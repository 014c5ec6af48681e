"""Family "ahead": already moving at 1-4 m/s with a sphere ahead at t = 0.

As when an obstacle is dropped in front of a vehicle in flight: the vehicle
starts at a steady speed v (level, the inner loop at rest) towards T, with a
sphere of seeded radius 0.3-1.5 m whose centre lies 0, 5, 10, 15 or 20 deg
off the heading (to a seeded side) and whose surface is ``gap`` away from the
vehicle's (0.05 to 5 m, seeded log-uniform). T lies beyond the sphere, on the heading. Each case is flown
with the safety layer on (variant ``brake``, the default) and off.

The gap that matters for a brake is the one along the velocity: how far the
vehicle flies straight on before it touches (infinite where the straight line
misses the sphere). Per speed and variant the row gives d_stop(v) of the core's
measured model (quadavoid_app.core.guidance.safety.stopping_distance), the
collision threshold (the largest gap along the velocity that still collided)
against it, and the collisions at a gap along the velocity of at least 1.15 x
d_stop(v) (the target: none).

    .venv/bin/python -m benchmarks.safety.ahead [--n 200] [--seed 0] [--laws thanh2018]
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from quadavoid_app.core import Obstacle, Scenario, validate
from quadavoid_app.core.guidance.safety import stopping_distance
from quadavoid_app.core.params import ControllerParams, SimParams, VehicleParams

from . import fly, standalone, tally

FAMILY = "ahead"
SPEEDS = (1.0, 2.0, 3.0, 4.0)
ANGLES_DEG = (0.0, 5.0, 10.0, 15.0, 20.0)
GAP_RANGE = (0.05, 5.0)
TARGET = 1.15
"""No collision where the gap along the velocity is at least TARGET x d_stop(v)."""
ALTITUDE = 10.0


def gap_along(dx: float, dy: float, rb: float) -> float:
    """Distance [m] along +x from the origin to the circle of radius rb about (dx, dy), inf
    where the line misses it."""
    if abs(dy) >= rb:
        return math.inf
    return max(0.0, dx - math.sqrt(rb * rb - dy * dy))


def cases(n: int, seed: int) -> list[dict[str, Any]]:
    """At least n cases: every speed and angle with n / 20 gaps (log-uniform), radii and
    sides seeded."""
    rng = np.random.default_rng(seed)
    n_gaps = max(2, math.ceil(n / (len(SPEEDS) * len(ANGLES_DEG))))
    r_mc = VehicleParams().radius
    out = []
    for v in SPEEDS:
        for a in ANGLES_DEG:
            for gap in np.exp(rng.uniform(math.log(GAP_RANGE[0]), math.log(GAP_RANGE[1]), n_gaps)):
                r = float(rng.uniform(0.3, 1.5))
                rb = r + r_mc
                th = math.radians(a) * (1.0 if rng.random() < 0.5 else -1.0)
                d = rb + float(gap)  # centre distance: the surfaces gap apart
                cx, cy = d * math.cos(th), d * math.sin(th)
                out.append({"speed": v, "angle_deg": a, "gap": float(gap), "radius": r, "centre": (cx, cy),
                            "gap_along": gap_along(cx, cy, rb)})
    return out


def scenario(case: dict[str, Any], law: str, safety: str, k: int) -> Scenario:
    cx, cy = case["centre"]
    target_x = cx + case["radius"] + 8.0
    return validate(Scenario(
        name=f"ahead-{k}", start=(0.0, 0.0, ALTITUDE), target=(target_x, 0.0, ALTITUDE),
        obstacles=(Obstacle("O1", (cx, cy, ALTITUDE), case["radius"]),),
        start_speed=case["speed"], start_heading=0.0,
        controller=replace(ControllerParams(), law=law, safety=safety),
        sim=SimParams(duration=40.0),
    ))


def run(n: int, seed: int, laws: list[str]) -> list[dict[str, Any]]:
    cs = cases(n, seed)
    vehicle = VehicleParams()
    g, tan_tilt = vehicle.gravity, math.tan(vehicle.max_tilt)
    rows = []
    for safety in ("brake", "off"):
        for law in laws:
            flown = fly([scenario(c, law, safety, k) for k, c in enumerate(cs)])
            for v in SPEEDS:
                mine = [(c, r) for c, r in zip(cs, flown, strict=True) if c["speed"] == v]
                d_stop = float(stopping_distance(v, g, tan_tilt))
                hit = [c["gap_along"] for c, r in mine if r["outcome"] == "collided"]
                thr = max(hit) if hit else 0.0
                rows.append(tally(
                    FAMILY, f"{v:g} m/s, safety {safety}", law, [r for _, r in mine],
                    d_stop=round(d_stop, 3),
                    threshold_gap=round(thr, 3) if math.isfinite(thr) else None,
                    threshold_x_dstop=round(thr / d_stop, 2) if math.isfinite(thr) else None,
                    collided_beyond_target=sum(1 for x in hit if x >= TARGET * d_stop),
                ))
    return rows


if __name__ == "__main__":
    standalone(run, __doc__)
