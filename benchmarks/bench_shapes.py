"""Batch throughput with 3D shapes, next to the sphere-only workload, in one sitting.

Vehicle-steps per second (full 6-DOF dynamics at 1 kHz, each vehicle flown
to its outcome, every core) of four workloads of N vehicles each, measured
interleaved so that they share the machine's load:

- ``spheres``: the four paper scenarios in turn (the sphere-only reference);
- ``fields``: seeded random fields of 3 to 6 spheres (examples/batch-random-fields.json);
- ``forest``: seeded forests of 3 to 6 vertical cylinders (examples/batch-forest.json);
- ``meshes``: the city-block scenario (a box, an L-shaped building and a
  tree, 28 covering columns, so 28 obstacle rows for the guidance).

Medians of ``--repeats`` rounds after a warm-up, with the ratio of each
workload to ``spheres`` measured in the same rounds, and the load average.

    .venv/bin/python benchmarks/bench_shapes.py [--n 1000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitting import record  # noqa: E402

from quadavoid_app.batch.runner import default_threads, run_batch  # noqa: E402
from quadavoid_app.batch.spec import RunSpec, load_batch_file, plan_batch  # noqa: E402
from quadavoid_app.scenario_io import load_scenario  # noqa: E402

TARGET = 10_000_000
"""Vehicle-steps per second asked of a 2-core machine."""
PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]


def _repeat(name: str, n: int) -> list[RunSpec]:
    scs = [load_scenario(s, ROOT / "scenarios") for s in (PAPER if name == "spheres" else [name])]
    return [RunSpec(index=i, scenario=scs[i % len(scs)], base=scs[i % len(scs)].name) for i in range(n)]


def _fields(path: str, n: int) -> list[RunSpec]:
    batch = load_batch_file(ROOT / "examples" / path).model_dump()
    batch["random"]["fields"] = n
    return list(plan_batch(batch, scenario_dir=ROOT / "scenarios").runs)


def workloads(n: int) -> dict[str, list[RunSpec]]:
    return {
        "spheres": _repeat("spheres", n),
        "fields": _fields("batch-random-fields.json", n),
        "forest": _fields("batch-forest.json", n),
        "meshes": _repeat("city-block", n),
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=1000, help="vehicles per workload")
    p.add_argument("--repeats", type=int, default=5, help="rounds (median reported)")
    p.add_argument("--threads", type=int, default=default_threads(), help="threads (default: every core)")
    args = p.parse_args()
    loads = workloads(args.n)
    print(f"cores: {default_threads()}, threads: {args.threads}, N: {args.n}, repeats: {args.repeats}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    run_batch(loads["meshes"][:2] + loads["spheres"][:2], threads=1)  # warm-up: kernel from the cache
    rates: dict[str, list[float]] = {name: [] for name in loads}
    for _ in range(args.repeats):
        for name, runs in loads.items():
            t0 = time.perf_counter()
            result = run_batch(runs, threads=args.threads)
            wall = time.perf_counter() - t0
            assert result.complete and not any(r["error"] for r in result.rows)
            rates[name].append(result.vehicle_steps / wall)
    ref = rates["spheres"]
    print(f"{'workload':<8} {'M steps/s':>10} {'(min-max)':>13} {'x target':>9} {'/ spheres':>10}")
    rows = []
    for name, r in rates.items():
        ratio = statistics.median(a / b for a, b in zip(r, ref, strict=True))
        med = statistics.median(r)
        print(f"{name:<8} {med / 1e6:>10.2f} {f'({min(r) / 1e6:.2f}-{max(r) / 1e6:.2f})':>13} "
              f"{med / TARGET:>9.2f} {ratio:>10.2f}")
        rows.append({"workload": name, "N": args.n, "M vehicle-steps/s": round(med / 1e6, 2),
                     "min-max": f"{min(r) / 1e6:.2f}-{max(r) / 1e6:.2f}", "x target": round(med / TARGET, 2),
                     "against spheres": round(ratio, 2)})
    print(f"written: {record('shapes', rows)}")
    print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
