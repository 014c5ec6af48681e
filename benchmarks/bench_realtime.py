"""Real-time factor of headless runs: simulated seconds per wall second, one vehicle, one core.

Each of the four paper scenarios runs to its outcome through
:func:`quadavoid_app.core.simulate` (full 6-DOF dynamics at 1 kHz, the
trajectory logged at 50 Hz, as ``quadavoid run`` does). The figure is the
median of ``--repeats`` timed runs after one warm-up (numba's on-disk cache
loads the kernel), with the range; the machine may be shared, so the load
average is printed too.

    .venv/bin/python benchmarks/bench_realtime.py [--repeats 9]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitting import header, load  # noqa: E402

from quadavoid_app.core import simulate  # noqa: E402
from quadavoid_app.scenario_io import load_scenario  # noqa: E402

PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]
TARGET = 8000
"""Real-time factor asked of one vehicle on one core at 1 kHz."""


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=9, help="timed runs per scenario (median reported)")
    args = p.parse_args()
    scenarios = [load_scenario(name, ROOT / "scenarios") for name in PAPER]
    print(header())
    simulate(scenarios[0])  # warm-up
    head = (f"{'scenario':<20} {'outcome':>8} {'sim [s]':>8} {'wall [ms]':>10} {'real-time x':>12} "
            f"{'(min-max)':>15} {'M steps/s':>10} {'x target':>9} {'cpu x':>7}")
    print(head)
    print("-" * len(head))
    for sc in scenarios:
        walls, cpus = [], []
        for _ in range(args.repeats):
            c0, t0 = time.thread_time(), time.perf_counter()
            res = simulate(sc)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.thread_time() - c0)
        sim_t = res.end_time
        factors = [sim_t / w for w in walls]
        wall = statistics.median(walls)
        steps = round(sim_t / sc.sim.dt)
        print(f"{sc.name:<20} {res.outcome.value:>8} {sim_t:>8.2f} {1000 * wall:>10.2f} "
              f"{statistics.median(factors):>12.0f} {f'({min(factors):.0f}-{max(factors):.0f})':>15} "
              f"{steps / wall / 1e6:>10.2f} {statistics.median(factors) / TARGET:>9.2f} "
              f"{sim_t / statistics.median(cpus):>7.0f}")
    print(f"load average after: {load()}")
    print(f"target: {TARGET}x real time; 'x target' is the median over it; 'cpu x' is simulated s "
          "per s of this thread's CPU time (what the run gets on a loaded machine)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
