"""Real-time factor of headless runs: simulated seconds per wall second, one vehicle, one core.

Each of the four paper scenarios runs to its outcome through
:func:`quadavoid_app.core.simulate` (full 6-DOF dynamics at 1 kHz, the
trajectory logged at 50 Hz, as ``quadavoid run`` does). The figure is the
median of ``--repeats`` timed runs after one warm-up (numba's on-disk cache
loads the kernel), with the range; the machine may be shared, so the load
average is printed too.

``--parts`` then splits a step's CPU time (medians over ``--repeats``): the
whole :func:`simulate`, the kernel's part of it (``Fleet.run``, so the rest is
Python: packing the scenario, reading the result), and the physics step alone
(:func:`.inner_loop.physics_step` at stride 1 in a compiled loop, from the
flight's state after 3 s, as :func:`.kernel.advance` calls it), so that the
kernel minus the physics is the guidance, the log and the loop. The target's
budget is 1e6 / TARGET ns a step in all.

    .venv/bin/python benchmarks/bench_realtime.py [--repeats 9] [--parts]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitting import header, load, record  # noqa: E402

from quadavoid_app.core import simulate  # noqa: E402
from quadavoid_app.scenario_io import load_scenario  # noqa: E402

PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]
TARGET = 8000
"""Real-time factor asked of one vehicle on one core at 1 kHz."""


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=9, help="timed runs per scenario (median reported)")
    p.add_argument("--parts", action="store_true",
                   help="also split a step's CPU time: Python, guidance/log/loop, physics")
    args = p.parse_args()
    scenarios = [load_scenario(name, ROOT / "scenarios") for name in PAPER]
    print(header())
    simulate(scenarios[0])  # warm-up
    head = (f"{'scenario':<20} {'outcome':>8} {'sim [s]':>8} {'wall [ms]':>10} {'real-time x':>12} "
            f"{'(min-max)':>15} {'M steps/s':>10} {'x target':>9} {'cpu x':>7}")
    print(head)
    print("-" * len(head))
    rows = []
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
        rows.append({"scenario": sc.name, "outcome": res.outcome.value, "simulated [s]": round(sim_t, 2),
                     "real-time x": round(statistics.median(factors)),
                     "min-max": f"{min(factors):.0f}-{max(factors):.0f}",
                     "M steps/s": round(steps / wall / 1e6, 2),
                     "cpu x": round(sim_t / statistics.median(cpus))})
    print(f"load average after: {load()}")
    print(f"written: {record('realtime', rows)}")
    print(f"target: {TARGET}x real time; 'x target' is the median over it; 'cpu x' is simulated s "
          "per s of this thread's CPU time (what the run gets on a loaded machine)")
    if args.parts:
        parts(scenarios, args.repeats)
    return 0


def parts(scenarios: list, repeats: int) -> None:
    """Print where a step's CPU time goes, per scenario (see the module's doc)."""
    import numba

    from quadavoid_app.core import Fleet
    from quadavoid_app.core import layout as L
    from quadavoid_app.core.inner_loop import physics_step

    @numba.njit(error_model="numpy", nogil=True)
    def physics_alone(X, CF, P, z_target, n):  # the call of kernel._advance_one, n times
        Xf, CFf, Pf = X.reshape(X.size), CF.reshape(CF.size), P.reshape(P.size)
        for _ in range(n):
            physics_step(Xf, 0, CFf, 0, Pf, 0, 1, z_target)

    head = (f"{'CPU ns a step':<20} {'simulate':>9} {'kernel':>8} {'physics':>8} {'Python':>8} "
            f"{'guid+log+loop':>14} {'budget':>7}")
    print()
    print(head)
    print("-" * len(head))
    rows = []
    for sc in scenarios:
        start = Fleet([sc], halt=True, log=True)
        start.advance(3000)
        z = float(start.TGT[0, 2])
        physics_alone(start.X.copy(), start.CF.copy(), start.P, z, 1)  # compiles
        whole, kernel, phys = [], [], []
        for _ in range(repeats):  # the three interleaved, so that a change of load hits all
            c0 = time.thread_time()
            fleet = Fleet([sc], halt=True, log=True)
            c1 = time.thread_time()
            fleet.run()
            c2 = time.thread_time()
            fleet.result(0)
            c3 = time.thread_time()
            steps = int(fleet.CI[0, L.CI_STEP])
            X, CF = start.X.copy(), start.CF.copy()
            c4 = time.thread_time()
            physics_alone(X, CF, start.P, z, steps)
            c5 = time.thread_time()
            whole.append(c3 - c0)
            kernel.append(c2 - c1)
            phys.append(c5 - c4)
        w, k, f = (1e9 * statistics.median(v) / steps for v in (whole, kernel, phys))
        print(f"{sc.name:<20} {w:>9.1f} {k:>8.1f} {f:>8.1f} {w - k:>8.1f} {k - f:>14.1f} "
              f"{1e9 / 1000 / TARGET:>7.1f}")
        rows.append({"scenario": sc.name, "simulate [ns]": round(w, 1), "kernel [ns]": round(k, 1),
                     "physics [ns]": round(f, 1), "Python [ns]": round(w - k, 1),
                     "guidance, log, loop [ns]": round(k - f, 1), "budget [ns]": 1e9 / 1000 / TARGET})
    print(f"load average after: {load()}")
    print(f"written: {record('realtime-parts', rows)}")


if __name__ == "__main__":
    sys.exit(main())
