"""The swarm benchmark: many vehicles in one scene, every law, both reciprocity settings.

Families (each vehicle bound for its own target, every vehicle flying the same law):

- ``swap``: N vehicles on a circle, each bound for the opposite point (the antipodal
  swap; N = 2 .. 64, radius 10 to 30 m);
- ``crossing``: four streams of N/4 vehicles, from the west, south, east and north,
  crossing at the centre;
- ``random``: N random start/target pairs among static spheres, every start clear of
  the other starts and of the obstacles by the vehicle's stopping distance from its
  start speed, every target clear of the others (seeded).

Columns: collisions between vehicles (``vv``: vehicles whose first collision was with a
vehicle) and with obstacles (``vo``), the least separation between two vehicles'
surfaces [m], deadlocks (vehicles that did not arrive within 3x their direct time at
cruise speed: the duration), the makespan [s], the path ratio (flown over straight, mean
over the arrived vehicles), and the CPU time per vehicle-step [us] (the flight's thread
time over the vehicles' physics steps). ``--scaling`` adds one row per N of a swap
flown by one law, to N = 256, for the cost per vehicle-step against N.

    .venv/bin/python benchmarks/bench_swarm.py [--sizes 2,4,8,16,32,64] [--laws ...]
        [--families swap,crossing,random] [--seeds 3] [--scaling 256] [--rvo2] [--no-record]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from sitting import header, record  # noqa: E402

from quadavoid_app.core import LAWS, Fleet, Scenario  # noqa: E402
from quadavoid_app.core.guidance.safety import stopping_distance  # noqa: E402
from quadavoid_app.core.layout import CI_STEP  # noqa: E402
from quadavoid_app.scenario_io import scenario_from_dict  # noqa: E402

ALTITUDE = 10.0


def _scene(name: str, pairs: list[tuple[list[float], list[float]]], law: str, reciprocity: str,
           obstacles: list[dict[str, Any]] | None = None) -> Scenario:
    """A scenario of the vehicles ``pairs`` (start, target), its duration 3x the longest
    direct time at cruise speed (a vehicle still flying then is deadlocked)."""
    cruise = 2.0
    longest = max(math.dist(s, t) for s, t in pairs)
    return scenario_from_dict({
        "name": name, "obstacles": obstacles or [],
        "vehicles": [{"id": f"V{k}", "start": s, "target": t} for k, (s, t) in enumerate(pairs)],
        "controller": {"law": law, "reciprocity": reciprocity, "cruise_speed": cruise},
        "sim": {"duration": 3.0 * longest / cruise + 5.0},
    })


def swap(n: int) -> list[tuple[list[float], list[float]]]:
    """The antipodal swap of n vehicles, on a circle of 10 to 30 m."""
    r = min(30.0, max(10.0, 0.47 * n))
    out = []
    for k in range(n):
        a = 2.0 * math.pi * k / n
        out.append(([r * math.cos(a), r * math.sin(a), ALTITUDE],
                    [-r * math.cos(a), -r * math.sin(a), ALTITUDE]))
    return out


def crossing(n: int) -> list[tuple[list[float], list[float]]]:
    """Four streams of n/4 vehicles, 4 m apart, the first 20 m out, each flying 40 m
    straight across the centre."""
    per = max(1, n // 4)
    out = []
    for d in range(4):
        a = math.pi / 2 * d
        ux, uy = math.cos(a), math.sin(a)
        for k in range(per):
            back = 20.0 + 4.0 * k
            out.append(([-back * ux, -back * uy, ALTITUDE],
                        [(40.0 - back) * ux, (40.0 - back) * uy, ALTITUDE]))
    return out


def random_field(n: int, seed: int) -> tuple[list[tuple[list[float], list[float]]], list[dict]]:
    """n start/target pairs and 10-30 spheres in a 60 m square (seeded): every start
    clear of the other starts and the obstacles by the stopping distance from the start
    speed (and both radii), every target clear of the obstacles and the other targets."""
    rng = np.random.default_rng(seed)
    half = 30.0
    r_mc = 0.35
    stop = stopping_distance(2.0, 9.81, math.tan(math.radians(35.0))) + 2 * r_mc
    obstacles: list[dict] = []
    for k in range(int(rng.integers(10, 31))):
        c = rng.uniform(-half + 6, half - 6, 2)
        obstacles.append({"id": f"O{k}", "position": [float(c[0]), float(c[1]), ALTITUDE],
                          "radius": float(rng.uniform(0.5, 2.0))})

    def clear(p: np.ndarray, taken: list[np.ndarray], gap: float) -> bool:
        for ob in obstacles:
            if math.dist(p, ob["position"][:2]) < ob["radius"] + r_mc + gap:
                return False
        return all(math.dist(p, q) >= gap for q in taken)

    starts: list[np.ndarray] = []
    targets: list[np.ndarray] = []
    while len(starts) < n:
        p = rng.uniform(-half, half, 2)
        if clear(p, starts, max(stop, 2 * r_mc + 0.5)):
            starts.append(p)
    while len(targets) < n:
        q = rng.uniform(-half, half, 2)
        if clear(q, targets, 2 * r_mc + 1.0) and math.dist(q, starts[len(targets)]) > 10.0:
            targets.append(q)
    pairs = [([float(s[0]), float(s[1]), ALTITUDE], [float(t[0]), float(t[1]), ALTITUDE])
             for s, t in zip(starts, targets, strict=True)]
    return pairs, obstacles


def fly(sc: Scenario) -> dict[str, Any]:
    """One scene to its end: the benchmark's columns."""
    fleet = Fleet([sc], halt=True, log=False)
    t0 = time.thread_time()
    fleet.run()
    cpu = time.thread_time() - t0
    rows = fleet.scene_rows(0)
    ids = {f.vehicle_id for f in fleet.scenarios}
    vv = vo = arrived = 0
    ratios = []
    arrivals = []
    steps = 0
    for i in rows:
        steps += int(fleet.CI[i, CI_STEP])
        res = fleet.events(i)
        hit = next((e for e in res if e.type == "collision"), None)
        if hit is not None:
            if hit.obstacle in ids:
                vv += 1
            else:
                vo += 1
        m = fleet.metrics(i)
        if m["outcome"] == "arrived":
            arrived += 1
            arrivals.append(m["arrival_time"])
            f = fleet.scenarios[i]
            ratios.append(m["path_length"] / math.dist(f.start, f.target))
    n = len(rows)
    sep = min(fleet.min_separation(i) for i in rows)
    return {
        "vehicles": n, "vv": vv, "vo": vo, "min_sep": round(sep, 3),
        "deadlocks": n - arrived - vv - vo, "arrived_pct": round(100.0 * arrived / n, 1),
        "makespan": round(max(arrivals), 2) if arrived == n else None,
        "path_ratio": round(float(np.mean(ratios)), 3) if ratios else None,
        "cpu_us_per_vehicle_step": round(1e6 * cpu / max(1, steps), 3),
    }


def fly_rvo2(pairs: list[tuple[list[float], list[float]]], obstacles: list[dict] | None,
             duration: float) -> dict[str, Any] | None:
    """The same starts and targets flown by ORCA itself as kinematic points (the RVO2
    library through its binding ``pyrvo``, the optional extra ``orca``): the vehicle's
    radius, cruise speed as the speed limit, D_detect as the neighbour distance, the VO
    horizon, a 10 ms step, obstacles as 16-gons round their circles; None without it."""
    try:
        import pyrvo
    except ImportError:
        return None
    r_mc, cruise, dt = 0.35, 2.0, 0.01
    sim = pyrvo.RVOSimulator(dt, 8.0, 16, 5.0, 5.0, r_mc, cruise)
    ids = [sim.add_agent((float(s[0]), float(s[1]))) for s, _ in pairs]
    for ob in obstacles or []:
        x, y, rad = ob["position"][0], ob["position"][1], ob["radius"]
        ring = rad / math.cos(math.pi / 16)  # the polygon contains the circle
        sim.add_obstacle([(x + ring * math.cos(2 * math.pi * k / 16),
                           y + ring * math.sin(2 * math.pi * k / 16)) for k in range(16)])
    if obstacles:
        sim.process_obstacles()
    n = len(pairs)
    goal = np.array([t[:2] for _, t in pairs])
    arrive = np.full(n, np.nan)
    path = np.zeros(n)
    last = np.array([s[:2] for s, _ in pairs], dtype=float)
    vv: set[int] = set()
    vo: set[int] = set()
    sep = math.inf
    steps = 0
    t0 = time.thread_time()
    for step in range(int(duration / dt)):
        pos = np.array([sim.get_agent_position(a).to_tuple() for a in ids])
        path += np.hypot(*(pos - last).T)
        last = pos
        gap = goal - pos
        dist = np.hypot(gap[:, 0], gap[:, 1])
        done = dist < 0.1
        arrive[done & np.isnan(arrive)] = step * dt
        if done.all():
            break
        for k, a in enumerate(ids):
            speed = min(cruise, 2.0 * dist[k])  # the approach slows within 1 m, as ours
            v = gap[k] / dist[k] * speed if dist[k] > 1e-9 else np.zeros(2)
            sim.set_agent_pref_velocity(a, (float(v[0]), float(v[1])))
        d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        sep = min(sep, float(d.min()) - 2 * r_mc)
        vv.update(int(k) for k in np.nonzero(d.min(axis=1) < 2 * r_mc)[0])
        for ob in obstacles or []:
            c = np.hypot(pos[:, 0] - ob["position"][0], pos[:, 1] - ob["position"][1])
            vo.update(int(k) for k in np.nonzero(c < ob["radius"] + r_mc)[0])
        sim.do_step()
        steps += n
    cpu = time.thread_time() - t0
    arrived = int(np.sum(~np.isnan(arrive)))
    ratios = [path[k] / math.dist(pairs[k][0][:2], pairs[k][1][:2]) for k in range(n)
              if not np.isnan(arrive[k])]
    return {"vehicles": n, "vv": len(vv), "vo": len(vo - vv), "min_sep": round(sep, 3),
            "deadlocks": n - arrived, "arrived_pct": round(100.0 * arrived / n, 1),
            "makespan": round(float(np.nanmax(arrive)), 2) if arrived == n else None,
            "path_ratio": round(float(np.mean(ratios)), 3) if ratios else None,
            "cpu_us_per_vehicle_step": round(1e6 * cpu / max(1, steps), 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="2,4,8,16,32,64", help="vehicles per scene (swap, crossing)")
    ap.add_argument("--random-sizes", default="8,16", help="vehicles per random scene")
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--reciprocity", default="reciprocal,full")
    ap.add_argument("--families", default="swap,crossing,random")
    ap.add_argument("--seeds", type=int, default=3, help="random scenes per size")
    ap.add_argument("--scaling", type=int, default=0,
                    help="largest N of the cost-per-step rows (a swap, thanh2018-relative); 0: none")
    ap.add_argument("--rvo2", action="store_true",
                    help="also fly ORCA itself as kinematic points (needs the extra 'orca': pyrvo)")
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()
    print(header())
    sizes = [int(s) for s in args.sizes.split(",") if s]
    laws = [s for s in args.laws.split(",") if s]
    recips = [s for s in args.reciprocity.split(",") if s]
    families = [s for s in args.families.split(",") if s]
    fly(_scene("warm-up", swap(2), "vo", "full"))  # the compiled kernel loaded before any timing
    rows: list[dict[str, Any]] = []
    for family in families:
        for law in laws + (["rvo2"] if args.rvo2 else []):
            for rec in recips:
                cases: list[tuple[str, Any]] = []
                if law == "rvo2" and rec != recips[0]:
                    continue  # ORCA itself is reciprocal by construction
                # (pairs, obstacles) of each scene of each size
                cases: list[tuple[int, list[tuple[list, list | None]]]] = []
                if family == "swap":
                    cases = [(n, [(swap(n), None)]) for n in sizes]
                elif family == "crossing":
                    cases = [(n, [(crossing(n), None)]) for n in sizes if n >= 4]
                else:
                    cases = [(n, [random_field(n, seed) for seed in range(args.seeds)])
                             for n in (int(s) for s in args.random_sizes.split(",") if s)]
                for size, scenes in cases:
                    if law == "rvo2":
                        flown = [fly_rvo2(p, o, _scene("x", p, "vo", rec, o).sim.duration)
                                 for p, o in scenes]
                        got = [g for g in flown if g is not None]
                        if not got:
                            print("rvo2: pyrvo is not installed (pip install '.[orca]')")
                            break
                    else:
                        got = [fly(_scene(f"{family}-{size}", p, law, rec, o)) for p, o in scenes]
                    row: dict[str, Any] = {"family": family, "n": size, "law": law,
                                           "reciprocity": "reciprocal" if law == "rvo2" else rec,
                                           "scenes": len(got)}
                    for key in ("vv", "vo", "deadlocks"):
                        row[key] = sum(g[key] for g in got)
                    row["min_sep"] = min(g["min_sep"] for g in got)
                    row["arrived_pct"] = round(float(np.mean([g["arrived_pct"] for g in got])), 1)
                    spans = [g["makespan"] for g in got]
                    row["makespan"] = None if None in spans else round(float(np.mean(spans)), 2)
                    ratios = [g["path_ratio"] for g in got if g["path_ratio"] is not None]
                    row["path_ratio"] = round(float(np.mean(ratios)), 3) if ratios else None
                    row["cpu_us_per_vehicle_step"] = float(np.median(
                        [g["cpu_us_per_vehicle_step"] for g in got]))
                    rows.append(row)
                    print(row, flush=True)
    n = 2
    while args.scaling and n <= args.scaling:
        got = fly(_scene(f"swap-{n}", swap(n), "thanh2018-relative", "reciprocal"))
        row = {"family": "scaling", "n": n, "law": "thanh2018-relative", "reciprocity": "reciprocal",
               "scenes": 1, **{k: v for k, v in got.items() if k != "vehicles"}}
        rows.append(row)
        print(row, flush=True)
        n *= 2
    print(f"load average at the end: {os.getloadavg()}")
    if not args.no_record:
        print(record("swarm", rows))


if __name__ == "__main__":
    main()
