"""Batch throughput: vehicle-steps per second of full 6-DOF dynamics at 1 kHz, both paths.

Flies N vehicles (N = 1, 100, 1000, optionally 10000) through the batch
runner, the path ``quadavoid batch`` and the API's jobs take, on every core,
each vehicle to its outcome, twice in the same run: ``lockstep`` (the
default: the vehicles of a block advance together, physics and inner loop in
packed instructions, core/lockstep.py) and ``sequential`` (each vehicle
through its own time loop, core/kernel.py: the batch path before lockstep).
Both give the same rows. A vehicle-step is one physics step (RK4 of eq. 1
plus the inner loop; the guidance runs every tenth); only the steps actually
flown count. Workloads:

- ``fields``: seeded random fields of 3 to 6 obstacles (examples/batch-random-fields.json),
  the workload of the 40 M vehicle-steps/s target;
- ``obst-K`` (``--obstacles``): seeded fields of exactly K obstacles (0, 3, 30, 64) of
  radius 0.3-0.8 m in a 28 m x 34 m area around the paper's path.

Each figure is the median of ``--repeats`` timed runs after one warm-up (the
kernel loads from numba's on-disk cache), with the range. The machine may be
shared: the load average before and after is printed; ``cpu/s`` is the rate
per second of this process's CPU time (wall rate / cpu rate is the number of
cores it actually got), and ``x seq`` is lockstep over sequential, measured
back to back.

The share of a lockstep vehicle-step spent in the physics (RK4 with the
inner loop) and in the inner loop alone is timed on a full block of lanes in
one thread (the least of 5 timings); the rest of the step's CPU time is the
guidance (every tenth step, ``bench_guidance.py --stages`` splits it), logging,
the lanes' bookkeeping and building each block's fleet and rows in Python.

    .venv/bin/python benchmarks/bench_fleet.py [--repeats 5] [--max-n 10000] [--threads 2]
        [--workloads fields,obst-0,obst-3,obst-30,obst-64] [--law vo] [--moving]

``--law`` flies another guidance law (default the paper's, ``thanh2018``);
``--moving`` sets the fields' obstacles moving at up to 1 m/s (half v0); ``--set``
sets fields on every run (wind, perception: the throughput in the real world).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitting import header, load, record  # noqa: E402

from quadavoid_app.batch.runner import default_threads, run_batch  # noqa: E402
from quadavoid_app.batch.spec import RunSpec, load_batch_file, plan_batch  # noqa: E402
from quadavoid_app.core import LAWS, Fleet, lockstep  # noqa: E402
from quadavoid_app.core import layout as L  # noqa: E402
from quadavoid_app.core._compile import jit  # noqa: E402
from quadavoid_app.core.inner_loop import inner_loop  # noqa: E402
from quadavoid_app.core.vecmath import sincos  # noqa: E402

TARGET = 40_000_000
"""Vehicle-steps per second asked of a 2-core machine on the random fields."""
ALL_WORKLOADS = ["fields", "obst-0", "obst-3", "obst-30", "obst-64"]


SETS: dict[str, object] = {}
"""Fields set on every run (``--set``), as a batch's overrides."""


def field_runs(n: int, law: str = "thanh2018", moving: bool = False) -> list[RunSpec]:
    batch = load_batch_file(ROOT / "examples" / "batch-random-fields.json").model_dump()
    batch["random"]["fields"] = n
    batch["overrides"]["controller.law"] = law
    batch["overrides"].update(SETS)
    if moving:
        batch["random"]["speed"] = (0.0, 1.0)
    return list(plan_batch(batch, scenario_dir=ROOT / "scenarios").runs)


def obstacle_runs(n: int, k: int) -> list[RunSpec]:
    if k == 0:
        spec = {"base": "paper-single-left", "overrides": {"sim.duration": 60, **SETS},
                "grid": {"controller.k1": [0.3] * n}}
        plan = plan_batch(spec, scenario_dir=ROOT / "scenarios")
        return [replace(r, scenario=replace(r.scenario, obstacles=())) for r in plan.runs]
    spec = {"base": "paper-single-left", "overrides": {"sim.duration": 60, **SETS},
            "random": {"fields": n, "seed": 13, "obstacles": [k, k], "radius": [0.3, 0.8],
                       "spacing": 0.5, "clearance": 2.0, "region": [[-8, -4], [20, 30]]}}
    return list(plan_batch(spec, scenario_dir=ROOT / "scenarios").runs)


def runs_for(workload: str, n: int, law: str = "thanh2018", moving: bool = False) -> list[RunSpec]:
    if workload == "fields":
        return field_runs(n, law, moving)
    runs = obstacle_runs(n, int(workload.split("-")[1]))
    return [replace(r, scenario=replace(r.scenario, controller=replace(r.scenario.controller, law=law)))
            for r in runs]


def measure(runs: list[RunSpec], threads: int, repeats: int, lockstep_on: bool):
    assert all(r.scenario.sim.dt == 0.001 for r in runs), "the target is at 1 kHz"
    walls, cpus, steps, rows = [], [], 0, None
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        # the flight alone: no solvability oracle in the rows
        result = run_batch(runs, threads=threads, lockstep=lockstep_on, oracle=False)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        steps = result.vehicle_steps
        assert result.complete and not any(r["error"] for r in result.rows)
        rows = result.rows
    return walls, cpus, steps, rows


@jit
def _physics_only(buf, n_steps):
    for _ in range(n_steps):
        lockstep.physics_lanes(buf, lockstep.LANES)


@jit
def _inner_loop_only(buf, n_steps):
    W = lockstep.LANES
    for _ in range(n_steps):
        for lane in range(W):
            x0 = lockstep.ROW_X * W + lane
            s = (buf[x0], buf[x0 + W], buf[x0 + 2 * W], buf[x0 + 3 * W], buf[x0 + 4 * W],
                 buf[x0 + 5 * W], buf[x0 + 6 * W], buf[x0 + 7 * W], buf[x0 + 8 * W],
                 buf[x0 + 9 * W], buf[x0 + 10 * W], buf[x0 + 11 * W])
            s_phi, c_phi = sincos(s[L.X_PHI])
            s_th, c_th = sincos(s[L.X_THETA])
            s_psi, c_psi = sincos(s[L.X_PSI])
            # the rotor speeds it stores depend on every input it returns
            inner_loop(s, c_phi, c_th, c_psi, s_psi, buf, lockstep.ROW_CF * W + lane, buf,
                       lockstep.ROW_P * W + lane, W, buf[lockstep.ROW_TZ * W + lane], 0.001)


def physics_ns(runs: list[RunSpec], n_steps: int = 20000) -> tuple[float, float]:
    """(physics, inner loop) CPU ns per vehicle-step on one full block of lanes in flight:
    the least of 5 timings (the machine may be shared: the least is the least disturbed)."""
    fleet = Fleet([r.scenario for r in runs[:lockstep.LANES]], log=False)
    fleet.advance(1000)  # in flight, set points from the guidance
    W = lockstep.LANES
    buf = np.zeros(lockstep.N_ROWS * W)
    for lane in range(W):
        i = lane % len(fleet.scenarios)
        buf[lockstep.ROW_X * W + lane::W][:L.N_X] = fleet.X[i]
        buf[lockstep.ROW_CF * W + lane::W][:L.CF_TRAIL] = fleet.CF[i, :L.CF_TRAIL]
        buf[lockstep.ROW_P * W + lane::W][:L.N_P] = fleet.P[i]
        buf[lockstep.ROW_TZ * W + lane] = fleet.TGT[i, 2]
    _physics_only(buf.copy(), 10)
    _inner_loop_only(buf.copy(), 10)
    out = []
    for fn in (_physics_only, _inner_loop_only):
        times = []
        for _ in range(5):
            b = buf.copy()
            t = time.thread_time()
            fn(b, n_steps)
            times.append(time.thread_time() - t)
        out.append(1e9 * min(times) / (n_steps * W))
    return out[0], out[1]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5, help="timed runs per figure (median reported)")
    p.add_argument("--max-n", type=int, default=1000, help="largest fleet (10000 adds a row)")
    p.add_argument("--threads", type=int, default=default_threads(), help="threads (default: every core)")
    p.add_argument("--workloads", default=",".join(ALL_WORKLOADS),
                   help=f"comma-separated, of {', '.join(ALL_WORKLOADS)}")
    p.add_argument("--law", choices=LAWS, default="thanh2018", help="guidance law flown")
    p.add_argument("--moving", action="store_true", help="fields: obstacles moving at up to 1 m/s")
    p.add_argument("--set", nargs="*", default=[], metavar="FIELD=JSON",
                   help="set a field on every run, e.g. environment.wind.turbulence='\"light\"' "
                        "perception.obstacle_noise=0.05")
    args = p.parse_args()
    for item in args.set:
        key, _, value = item.partition("=")
        SETS[key] = json.loads(value)

    sizes = [n for n in (1, 100, 1000, 10000) if n <= args.max_n]
    workloads = [w.strip() for w in args.workloads.split(",") if w.strip()]
    packed, scalar = lockstep.packed_instructions()
    print(f"cores available: {default_threads()}, threads used: {args.threads}, repeats: {args.repeats}, "
          f"lanes: {lockstep.LANES}, law: {args.law}{', moving obstacles' if args.moving else ''}"
          f"{', set: ' + json.dumps(SETS) if SETS else ''}")
    print(f"lane loop: {packed} packed double instructions (ymm/zmm), {scalar} scalar")
    print(header())
    for on in (True, False):
        run_batch(field_runs(2), threads=1, lockstep=on)  # warm-up: load both paths from numba's cache

    head = (f"{'workload':<8} {'N':>6} {'path':<10} {'steps':>11} {'wall [s]':>9} {'M steps/s':>10} "
            f"{'(min-max)':>13} {'M cpu/s':>8} {'x seq':>6}")
    print(head)
    print("-" * len(head))
    table: list[dict] = []
    for workload in workloads:
        for n in sizes:
            runs = runs_for(workload, n, args.law, args.moving)
            threads = min(args.threads, n)
            medians = {}
            rows = {}
            for name, on in (("sequential", False), ("lockstep", True)):
                walls, cpus, steps, rows[name] = measure(runs, threads, args.repeats, on)
                rates = [steps / w for w in walls]
                medians[name] = statistics.median(rates)
                ratio = f"{medians[name] / medians['sequential']:.2f}"
                print(f"{workload:<8} {n:>6} {name:<10} {steps:>11} {statistics.median(walls):>9.3f} "
                      f"{medians[name] / 1e6:>10.2f} "
                      f"{f'({min(rates) / 1e6:.2f}-{max(rates) / 1e6:.2f})':>13} "
                      f"{steps / statistics.median(cpus) / 1e6:>8.2f} {ratio:>6}", flush=True)
                table.append({"workload": workload, "N": n, "path": name, "law": args.law,
                              "moving": args.moving, "M vehicle-steps/s": round(medians[name] / 1e6, 2),
                              "min-max": f"{min(rates) / 1e6:.2f}-{max(rates) / 1e6:.2f}",
                              "M per CPU s": round(steps / statistics.median(cpus) / 1e6, 2)})
            assert rows["sequential"] == rows["lockstep"], "the two paths gave different rows"
            if n == sizes[-1]:
                phys, inner = physics_ns(runs)
                total = 1e9 / (steps / statistics.median(cpus))  # lockstep CPU ns per vehicle-step
                print(f"{'':<8} {'':>6} shares of a lockstep step ({total:.1f} cpu ns): physics "
                      f"{phys:.1f} ns ({100 * phys / total:.0f}%, of which inner loop {inner:.1f} ns), "
                      f"guidance, logging and bookkeeping {total - phys:.1f} ns "
                      f"({100 * (total - phys) / total:.0f}%)", flush=True)
                table[-1].update({"physics [ns]": round(phys, 1),
                                  "guidance, logging, bookkeeping [ns]": round(total - phys, 1)})
    print(f"load average after: {load()}")
    print(f"written: {record('fleet', table)}")
    print(f"target: {TARGET / 1e6:.0f} M vehicle-steps/s on 2 cores (fields, N = 10000); "
          "'x seq' is lockstep over sequential in this run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
