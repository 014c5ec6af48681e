"""Moving encounters with static spheres mixed in, for every law.

Five kinds of encounter, each a seeded family: a mover ``crossing`` the
vehicle's line, one coming ``head-on``, ``overtaking`` a slow mover ahead
(0.3-0.7x cruise, same direction), being ``overtaken`` by a faster one from
behind (1.2-1.5x cruise), and a mover ``turning`` onto the vehicle's line
(a polyline that first runs beside it, then turns across). The vehicle flies
from (0, 0, 10) to (40, 0, 10) at cruise (2 m/s); the first mover is placed
so that, flown straight, vehicle and mover meet at a point 12-28 m along the
line within a fraction of their radii. 0-4 further movers cross or come
head-on at 0.3-1.5x cruise elsewhere on the line, and 0-10 static spheres
stand in the corridor (never within 2 m of the start or T). The family
``slow`` mixes crossing, head-on, overtaking and turning movers at only
0.3-0.5x cruise.

Every case is flown by each law; the avoidability oracle
(:mod:`quadavoid_app.avoidability`) says which cases some escape within the
vehicle's limits can survive. Columns beyond the runner's: ``static_collisions``
(runs that ended on a sphere at rest), ``avoidable`` (cases the oracle calls
avoidable) and ``collided_avoidable`` (collisions among those).

    .venv/bin/python -m benchmarks.safety.movers [--n 200] [--seed 1] [--laws a,b]

(prints the family's table; ``benchmarks/bench_safety.py`` runs it with the others and
records the whole table).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from quadavoid_app.avoidability import avoidable
from quadavoid_app.core import LAWS, Fleet, Scenario
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import scenario_from_dict

from . import standalone

FAMILY = "movers"
KINDS = ("crossing", "head-on", "overtaking", "overtaken", "turning")
"""The five encounters; ``slow`` is the sixth variant (slow movers of the first four
kinds but overtaken, which needs a faster mover)."""
VARIANTS = (*KINDS, "slow")

START = (0.0, 0.0, 10.0)
TARGET = (40.0, 0.0, 10.0)
CRUISE = 2.0  # the default cruise speed [m/s]
R_MC = 0.35  # the default vehicle radius [m]
DURATION = 90.0  # [s]
BLOCK = 64  # runs flown as one fleet


def _unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def _meet(rng: np.random.Generator, lo: float = 12.0, hi: float = 28.0) -> tuple[np.ndarray, float]:
    """A meeting point on the line [m] and when the vehicle, at cruise, reaches it [s]."""
    x = rng.uniform(lo, hi)
    return np.array([x, 0.0]), x / CRUISE


def _mover(kind: str, rng: np.random.Generator, speed: float, radius: float,
           lo: float = 12.0, hi: float = 28.0) -> dict[str, Any]:
    """One mover of ``kind`` [speed m/s, radius m] on a collision course with the
    vehicle's straight flight (missing it by at most half the sum of radii)."""
    e, t_e = _meet(rng, lo, hi)
    e[1] = rng.uniform(-0.5, 0.5) * (radius + R_MC)
    z = START[2]
    if kind == "turning":
        # first beside the line, then across it: the turn comes 40-70 % of the way in
        side = rng.choice([-1.0, 1.0])
        phi2 = side * -rng.uniform(math.radians(60), math.radians(120))  # onto the line
        phi1 = phi2 + side * rng.uniform(math.radians(45), math.radians(90))
        t1 = rng.uniform(0.4, 0.7) * t_e
        w1 = e - speed * (t_e - t1) * _unit(phi2)
        w0 = w1 - speed * t1 * _unit(phi1)
        w2 = e + 40.0 * _unit(phi2)
        return {"radius": radius, "path": {
            "waypoints": [[*w0, z], [*w1, z], [*w2, z]], "speed": speed, "loop": False}}
    if kind == "crossing":
        phi = rng.choice([-1.0, 1.0]) * rng.uniform(math.radians(60), math.radians(120))
    elif kind == "head-on":
        phi = math.pi + rng.uniform(-math.radians(15), math.radians(15))
    else:  # overtaking a slower one or overtaken by a faster one: the same direction
        phi = rng.uniform(-math.radians(10), math.radians(10))
    u = _unit(phi)
    p0 = e - speed * t_e * u
    return {"radius": radius, "position": [*p0, z], "velocity": [*(speed * u), 0.0]}


def _first_position(ob: dict[str, Any]) -> np.ndarray:
    if "path" in ob:
        return np.array(ob["path"]["waypoints"][0][:2])
    return np.array(ob["position"][:2])


def encounter(variant: str, rng: np.random.Generator, law: str = "thanh2018") -> dict[str, Any]:
    """One seeded case of ``variant`` as a scenario dict."""
    while True:
        slow = variant == "slow"
        kind = rng.choice(["crossing", "head-on", "overtaking", "turning"]) if slow else variant
        if slow:
            factor = rng.uniform(0.3, 0.5)
        elif kind == "overtaking":
            factor = rng.uniform(0.3, 0.7)
        elif kind == "overtaken":
            factor = rng.uniform(1.2, 1.5)
        else:
            factor = rng.uniform(0.3, 1.5)
        movers = [_mover(str(kind), rng, factor * CRUISE, rng.uniform(0.5, 1.2))]
        for _ in range(int(rng.integers(0, 5))):
            extra = str(rng.choice(["crossing", "head-on"]))
            f = rng.uniform(0.3, 0.5) if slow else rng.uniform(0.3, 1.5)
            movers.append(_mover(extra, rng, f * CRUISE, rng.uniform(0.5, 1.2), 8.0, 36.0))
        statics = []
        for _ in range(int(rng.integers(0, 11))):
            r = rng.uniform(0.5, 1.5)
            c = np.array([rng.uniform(5.0, 35.0), rng.uniform(-6.0, 6.0)])
            if min(math.dist(c, START[:2]), math.dist(c, TARGET[:2])) > r + R_MC + 2.0:
                statics.append({"radius": r, "position": [*c, START[2]]})
        # every mover clear of the start and T by 3 m at t = 0
        if not all(min(math.dist(_first_position(m), START[:2]),
                       math.dist(_first_position(m), TARGET[:2])) > m["radius"] + R_MC + 3.0
                   for m in movers):
            continue
        obstacles = [{"id": f"O{k + 1}", **ob} for k, ob in enumerate(movers + statics)]
        case = {"name": f"movers-{variant}", "start": {"position": list(START)},
                "target": {"position": list(TARGET)}, "obstacles": obstacles,
                "controller": {"law": law}, "sim": {"duration": DURATION}}
        try:
            scenario_from_dict(case)
        except InvalidInput:
            continue
        return case


def cases(variant: str, n: int, seed: int) -> list[dict[str, Any]]:
    """The ``n`` seeded cases of ``variant`` (the same for every law)."""
    rng = np.random.default_rng([seed, VARIANTS.index(variant)])
    return [encounter(variant, rng) for _ in range(n)]


def with_law(case: dict[str, Any], law: str) -> Scenario:
    return scenario_from_dict({**case, "controller": {"law": law}})


def fly(scenarios: Sequence[Scenario]) -> list[dict[str, Any]]:
    """Each scenario's outcome and, if it collided, whether on an obstacle at rest."""
    out: list[dict[str, Any]] = []
    for a in range(0, len(scenarios), BLOCK):
        block = list(scenarios[a:a + BLOCK])
        fleet = Fleet(block, halt=True, log=False, lockstep=True)
        fleet.run()
        for i, sc in enumerate(block):
            outcome = (fleet.outcome(i) or "timeout")
            hit = next((e.obstacle for e in fleet.events(i) if e.type == "collision"), None)
            static = None
            if outcome == "collided" and hit is not None:
                static = not sc.obstacle(hit).moving
            out.append({"outcome": str(outcome), "static_hit": static,
                        "min_clearance": float(fleet.metrics(i)["min_clearance"])})
    return out


def run(n: int, seed: int, laws: list[str],
        variants: Sequence[str] = VARIANTS) -> list[dict[str, Any]]:
    """The family's rows: one per variant and law (the benchmark runner's interface)."""
    rows: list[dict[str, Any]] = []
    for variant in variants:
        batch = cases(variant, n, seed)
        base = [with_law(c, "thanh2018") for c in batch]
        t0 = time.process_time()
        ok = [avoidable(sc) for sc in base]
        oracle_cpu = time.process_time() - t0
        for law in laws:
            t0 = time.process_time()
            flown = fly([with_law(c, law) for c in batch])
            flight_cpu = time.process_time() - t0
            collided = [f["outcome"] == "collided" for f in flown]
            rows.append({
                "family": FAMILY, "variant": variant, "law": law, "cases": n,
                "collided": sum(collided),
                "arrived": sum(f["outcome"] == "arrived" for f in flown),
                "stuck": sum(f["outcome"] == "stuck" for f in flown),
                "timeout": sum(f["outcome"] == "timeout" for f in flown),
                "static_collisions": sum(f["static_hit"] is True for f in flown),
                "avoidable": sum(ok),
                "collided_avoidable": sum(c and a for c, a in zip(collided, ok, strict=True)),
                "oracle_cpu_ms_per_case": round(1e3 * oracle_cpu / n, 1),
                "flight_cpu_ms_per_case": round(1e3 * flight_cpu / n, 1),
            })
    return rows


if __name__ == "__main__":
    standalone(run, __doc__, seed=1, laws=",".join(LAWS))
