"""The guidance alone: CPU ns per guidance update, every obstacle measured or the far ones skipped.

A block of vehicles of a bench_fleet workload is flown 5 s into its fields
(the lockstep path, no log), then the guidance update of every vehicle is
timed on copies of that state, ``--calls`` updates each, with the distance
bound on (obstacles sure to be beyond the sensor are not measured: what a
batch does) and off (every obstacle measured at every update: what single
runs and the live session do). Both give the same decisions; the figure is
the least of ``--repeats`` timings per setting, taken alternately (the
machine may be shared: the least is the one least disturbed).

    .venv/bin/python benchmarks/bench_guidance.py [--workloads fields,obst-3,obst-30,obst-64]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench_fleet import ALL_WORKLOADS, runs_for  # noqa: E402
from sitting import header, load  # noqa: E402

from quadavoid_app.core import Fleet  # noqa: E402
from quadavoid_app.core import layout as L  # noqa: E402
from quadavoid_app.core._compile import borrow, jit  # noqa: E402
from quadavoid_app.core.guidance import guidance  # noqa: E402
from quadavoid_app.core.kernel import guidance_scratch  # noqa: E402


@jit
def _updates(skip_far, calls, X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, t, scratch_f, scratch_i):
    _updates_borrowed(skip_far, calls, borrow(X), borrow(CF), borrow(CI), borrow(P), borrow(TGT),
                      borrow(OBS), borrow(NOBS), borrow(OI), borrow(OF), borrow(EV), t,
                      borrow(scratch_f), borrow(scratch_i))


@jit
def _updates_borrowed(skip_far, calls, X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, t, scratch_f,
                      scratch_i):
    for _ in range(calls):
        for i in range(X.shape[0]):
            guidance(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, i, t, skip_far, scratch_f, scratch_i)


def per_update_ns(workload: str, n: int, calls: int, repeats: int) -> dict[bool, float]:
    fleet = Fleet([r.scenario for r in runs_for(workload, n)], halt=False, log=False, lockstep=True)
    fleet.advance(5000)
    t = float(fleet.CI[0, L.CI_STEP]) * float(fleet.P[0, L.P_DT])
    state = (fleet.X, fleet.CF, fleet.CI, fleet.P, fleet.TGT, fleet.OBS, fleet.NOBS, fleet.OI,
             fleet.OF, fleet.EV)
    best = {True: float("inf"), False: float("inf")}
    for _ in range(repeats):
        for skip in (False, True):
            arrays = [a.copy() for a in state]
            scratch = guidance_scratch(fleet.OBS)
            _updates(skip, 2, *arrays, t, *scratch)  # the first measurements: where the bounds start
            c0 = time.thread_time()
            _updates(skip, calls, *arrays, t, *scratch)
            best[skip] = min(best[skip], time.thread_time() - c0)
    return {skip: 1e9 * s / (calls * n) for skip, s in best.items()}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workloads", default=",".join(ALL_WORKLOADS))
    p.add_argument("--vehicles", type=int, default=128)
    p.add_argument("--calls", type=int, default=50, help="updates of each vehicle per timing")
    p.add_argument("--repeats", type=int, default=8)
    args = p.parse_args()
    print(header())
    print(f"{'workload':<8} {'all measured [ns]':>18} {'far skipped [ns]':>17} {'ratio':>6}")
    for workload in [w.strip() for w in args.workloads.split(",") if w.strip()]:
        ns = per_update_ns(workload, args.vehicles, args.calls, args.repeats)
        print(f"{workload:<8} {ns[False]:>18.0f} {ns[True]:>17.0f} {ns[True] / ns[False]:>6.2f}",
              flush=True)
    print(f"load average after: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
