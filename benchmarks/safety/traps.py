"""Safety family ``traps``: U-shaped traps of spheres, escape on and off.

Each case is a U of spheres drawn with a seeded generator independent of the
batch runner's: depth 3-12 m, half width 1.8-4 m, sphere radius 0.6-1.2 m, the
gap between neighbours' boundary circles (R_ob + R_mc) -0.6 to 0.25 m
(overlapping, or a slit narrower than the solvability oracle's 0.3 m corridor),
rotated anywhere; T 4-10 m behind its bottom, the vehicle starting inside the U
(at least 2 m off its bottom) or up to 3 m before its mouth, at 0-2 m/s within
60 deg of the U's axis.
The U is open, so every case is solvable (round the mouth). Flown for 900 s,
with the escape on (``controller.escape = "follow"``) and off (the paper's law
alone).

A quarter as many closed cases put T inside a ring of overlapping spheres
(radius 3-6 m, spheres 0.8-1.2 m, neighbours' boundary circles overlapping by
0.4 m or more), the vehicle 3-8 m outside it: unreachable, flown with the
escape on.

Targets: U, escape on: every run arrives, none times out; U, escape off: no
run collides and every run ends (arrived or stuck); closed: every run ends
stuck, none times out.

    .venv/bin/python -m benchmarks.safety.traps [--n 200] [--seed 1] [--laws thanh2018]
"""

from __future__ import annotations

import math

import numpy as np

from quadavoid_app.core import Fleet
from quadavoid_app.scenario_io import scenario_from_dict

from . import standalone

DURATION = 900.0
"""Simulated time a run gets [s] (the budget the loops were seen to fill)."""
ALTITUDE = 10.0


def u_trap(rng: np.random.Generator) -> dict:
    """One U-trap case as scenario fields: start (position, speed, heading), target and
    obstacle (x, y, r) rows."""
    depth = rng.uniform(3.0, 12.0)
    r = rng.uniform(0.6, 1.2)
    half = rng.uniform(max(1.8, r + 1.0), 4.0)
    # the gap between neighbours' boundary circles (R_ob + R_mc): from overlapping
    # spheres to a slit narrower than the oracle's 0.3 m corridor
    step = 2.0 * (r + 0.35) + rng.uniform(-0.6, 0.25)
    local: list[tuple[float, float]] = []
    n_bottom = max(2, math.ceil(2 * half / step))
    local += [(0.0, float(y)) for y in np.linspace(-half, half, n_bottom + 1)]
    n_side = max(1, math.ceil(depth / step))
    for x in np.linspace(-depth, 0.0, n_side + 1)[:-1]:
        local += [(float(x), -half), (float(x), half)]
    # inside the U, at least 2 m off its bottom's boundary, or before its mouth
    deepest = -(r + 0.35 + 2.0)
    inside = rng.random() < 0.7 and deepest > -depth + 0.3
    sx = rng.uniform(-depth + 0.3, deepest) if inside else -depth - rng.uniform(0.5, 3.0)
    sy = rng.uniform(-1.0, 1.0) * max(0.0, half - r - 1.0)
    tx = rng.uniform(4.0, 10.0) + r
    ty = rng.uniform(-2.0, 2.0)
    a = rng.uniform(-math.pi, math.pi)
    ox, oy = rng.uniform(-20.0, 20.0, 2)
    c, s = math.cos(a), math.sin(a)

    def place(x: float, y: float) -> tuple[float, float]:
        return ox + c * x - s * y, oy + s * x + c * y

    # heading within 60 deg of the U's axis towards its bottom
    heading = a + rng.uniform(-1.0, 1.0) * math.radians(60.0)
    return {"start": place(sx, sy), "target": place(tx, ty),
            "speed": float(rng.uniform(0.0, 2.0)), "heading_deg": math.degrees(heading),
            "obstacles": [(*place(x, y), r) for x, y in local]}


def ring(rng: np.random.Generator) -> dict:
    """One closed case: T inside a ring of overlapping spheres (unreachable), the
    vehicle outside it."""
    R = rng.uniform(3.0, 6.0)
    r = rng.uniform(0.8, 1.2)
    # neighbours' boundary circles (R_ob + R_mc) overlap by at least 0.4 m
    n = math.ceil(math.pi / math.asin(min(1.0, (r + 0.35 - 0.2) / R)))
    a0 = rng.uniform(0.0, 2.0 * math.pi)
    ox, oy = rng.uniform(-20.0, 20.0, 2)
    bearing = rng.uniform(-math.pi, math.pi)
    d = R + r + rng.uniform(3.0, 8.0)
    start = (ox + d * math.cos(bearing), oy + d * math.sin(bearing))
    return {"start": start, "target": (ox, oy), "speed": float(rng.uniform(0.0, 2.0)),
            "heading_deg": math.degrees(bearing + math.pi + rng.uniform(-0.5, 0.5)),
            "obstacles": [(ox + R * math.cos(a0 + 2 * math.pi * k / n),
                           oy + R * math.sin(a0 + 2 * math.pi * k / n), r) for k in range(n)]}


def scenario(case: dict, escape: str, law: str, duration: float = DURATION):
    """The case as a validated scenario."""
    (sx, sy), (tx, ty) = case["start"], case["target"]
    return scenario_from_dict({
        "name": "u-trap",
        "start": {"position": [sx, sy, ALTITUDE], "speed": case["speed"],
                  "heading_deg": case["heading_deg"]},
        "target": {"position": [tx, ty, ALTITUDE]},
        "obstacles": [{"id": f"O{k}", "position": [x, y, ALTITUDE], "radius": r}
                      for k, (x, y, r) in enumerate(case["obstacles"])],
        "controller": {"escape": escape, "law": law},
        "sim": {"duration": duration},
    })


def cases(n: int, seed: int, closed: bool = False) -> list[dict]:
    """n seeded U-trap cases (``closed``: rings round T)."""
    rng = np.random.default_rng([seed, 22 if closed else 21])
    return [ring(rng) if closed else u_trap(rng) for _ in range(n)]


def fly(scenarios: list) -> list[dict]:
    """Fly the scenarios side by side; each run's outcome and end time [s]."""
    fleet = Fleet(scenarios, halt=True, log=False, lockstep=True)
    fleet.run()
    return [fleet.metrics(i) for i in range(len(scenarios))]


def run(n: int, seed: int, laws: list[str]) -> list[dict]:
    """Rows of the family: one per escape setting and law (see the module's docstring)."""
    drawn = {"U": cases(n, seed), "closed ring": cases(max(1, n // 4), seed, closed=True)}
    rows = []
    for law in laws:
        for (kind, escape) in (("U", "follow"), ("U", "none"), ("closed ring", "follow")):
            out = fly([scenario(c, escape, law) for c in drawn[kind]])
            outcomes = [m["outcome"] or "timeout" for m in out]
            ends = [m["end_time"] for m in out if m["outcome"] == "arrived"]
            rows.append({
                "family": "traps",
                "variant": f"{kind}, escape {'on' if escape == 'follow' else 'off'}",
                "law": law, "cases": len(out),
                "collided": outcomes.count("collided"), "arrived": outcomes.count("arrived"),
                "stuck": outcomes.count("stuck"), "timeout": outcomes.count("timeout"),
                "arrival_p50_s": round(float(np.median(ends)), 1) if ends else None,
                "arrival_max_s": round(float(np.max(ends)), 1) if ends else None,
            })
    return rows


if __name__ == "__main__":
    standalone(run, __doc__, seed=1)
