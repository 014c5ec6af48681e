"""Batch throughput: vehicle-steps per second of full 6-DOF dynamics at 1 kHz.

Flies N vehicles (N = 1, 100, 1000, optionally 10000) through the batch
runner, the path ``quadavoid batch`` and the API's jobs take: the one kernel
(core/kernel.py) on every core, each vehicle to its outcome. A vehicle-step
is one physics step (RK4 of eq. 1 plus the inner loop; the guidance runs
every tenth); only the steps actually flown count. Two workloads:

- ``paper``: the four paper scenarios in turn (1 or 3 obstacles);
- ``fields``: seeded random fields of 3 to 6 obstacles (examples/batch-random-fields.json).

``--law`` flies another guidance law (default the paper's, ``thanh2018``);
``--moving`` sets the fields' obstacles moving at up to 1 m/s (half v0).

Each figure is the median of ``--repeats`` timed runs after one warm-up
(the kernel loads from numba's on-disk cache), printed with the range and
the ratio to the target of 10 million vehicle-steps/s. The machine may be
shared: the load average before and after is printed, and ``cpu/s`` is the
rate per second of this process's CPU time (wall rate / cpu rate is the
number of cores it actually got).

    .venv/bin/python benchmarks/bench_fleet.py [--repeats 5] [--max-n 10000] [--threads 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from quadavoid_app.batch.runner import default_threads, run_batch  # noqa: E402
from quadavoid_app.batch.spec import RunSpec, load_batch_file, plan_batch  # noqa: E402
from quadavoid_app.core import LAWS  # noqa: E402
from quadavoid_app.scenario_io import load_scenario  # noqa: E402

TARGET = 10_000_000
"""Vehicle-steps per second asked of a 2-core machine."""
PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]


def paper_runs(n: int, law: str = "thanh2018") -> list[RunSpec]:
    scs = [load_scenario(name, ROOT / "scenarios") for name in PAPER]
    scs = [replace(sc, controller=replace(sc.controller, law=law)) for sc in scs]
    return [RunSpec(index=i, scenario=scs[i % 4], base=scs[i % 4].name) for i in range(n)]


def field_runs(n: int, law: str = "thanh2018", moving: bool = False) -> list[RunSpec]:
    batch = load_batch_file(ROOT / "examples" / "batch-random-fields.json").model_dump()
    batch["random"]["fields"] = n
    batch["overrides"]["controller.law"] = law
    if moving:
        batch["random"]["speed"] = (0.0, 1.0)
    return list(plan_batch(batch, scenario_dir=ROOT / "scenarios").runs)


def measure(runs: list[RunSpec], threads: int, repeats: int) -> tuple[list[float], list[float], int]:
    assert all(r.scenario.sim.dt == 0.001 for r in runs), "the target is at 1 kHz"
    walls, cpus, steps = [], [], 0
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        result = run_batch(runs, threads=threads)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        steps = result.vehicle_steps
        assert result.complete and not any(r["error"] for r in result.rows)
    return walls, cpus, steps


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5, help="timed runs per figure (median reported)")
    p.add_argument("--max-n", type=int, default=1000, help="largest fleet (10000 adds a row)")
    p.add_argument("--threads", type=int, default=default_threads(), help="threads (default: every core)")
    p.add_argument("--workload", choices=["paper", "fields", "both"], default="both")
    p.add_argument("--law", choices=LAWS, default="thanh2018", help="guidance law flown")
    p.add_argument("--moving", action="store_true", help="fields: obstacles moving up to 1 m/s")
    args = p.parse_args()

    sizes = [n for n in (1, 100, 1000, 10000) if n <= args.max_n]
    workloads = ["paper", "fields"] if args.workload == "both" else [args.workload]
    print(f"cores available: {default_threads()}, threads used: {args.threads}, repeats: {args.repeats}, "
          f"law: {args.law}{', moving obstacles' if args.moving else ''}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    run_batch(paper_runs(2), threads=1)  # warm-up: load the kernel from numba's cache

    head = (f"{'workload':<8} {'N':>6} {'steps':>11} {'wall [s]':>9} {'M steps/s':>10} "
            f"{'(min-max)':>13} {'M cpu/s':>8} {'x target':>9}")
    print(head)
    print("-" * len(head))
    for workload in workloads:
        for n in sizes:
            runs = (paper_runs(n, args.law) if workload == "paper"
                    else field_runs(n, args.law, args.moving))
            threads = min(args.threads, n)
            repeats = args.repeats if n <= 1000 else max(1, args.repeats // 2)
            walls, cpus, steps = measure(runs, threads, repeats)
            rates = [steps / w for w in walls]
            med = statistics.median(rates)
            cpu_rate = steps / statistics.median(cpus)
            print(f"{workload:<8} {n:>6} {steps:>11} {statistics.median(walls):>9.3f} {med / 1e6:>10.2f} "
                  f"{f'({min(rates) / 1e6:.2f}-{max(rates) / 1e6:.2f})':>13} {cpu_rate / 1e6:>8.2f} "
                  f"{med / TARGET:>9.2f}")
    print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"target: {TARGET / 1e6:.0f} M vehicle-steps/s on 2 cores; 'x target' is the median over it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
