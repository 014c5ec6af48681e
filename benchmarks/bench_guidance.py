"""The guidance alone: CPU ns per guidance update, every obstacle measured or the far ones skipped.

A block of vehicles of a bench_fleet workload is flown 5 s into its fields
(the lockstep path, no log), then the guidance update of every vehicle is
timed on copies of that state, ``--calls`` updates each, with the distance
bound on (obstacles sure to be beyond the sensor are not measured: what a
batch does) and off (every obstacle measured at every update: what single
runs and the live session do). Both give the same decisions; the figure is
the least of ``--repeats`` timings per setting, taken alternately (the
machine may be shared: the least is the one least disturbed).

``--stages`` splits a batch's update (far skipped) by stage on the ``--at``
times of each workload's flight: the update cut short after each stage of
:func:`quadavoid_app.core.guidance.pipeline.guidance` in turn (the state and the
bearings, moving the obstacles and perceiving, the contact monitor, the mode
machine, the law, the shaping, the stuck monitor), each cumulative figure timed
as above, a stage's share the difference to the one before. The cut copy of
the pipeline is checked against the pipeline itself: uncut, it leaves the same
arrays, bit for bit.

    .venv/bin/python benchmarks/bench_guidance.py [--workloads fields,obst-3,obst-30,obst-64]
        [--stages [--at 2,5,8]]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench_fleet import ALL_WORKLOADS, runs_for  # noqa: E402
from sitting import header, load, record  # noqa: E402

from quadavoid_app.core import Fleet  # noqa: E402
from quadavoid_app.core import layout as L  # noqa: E402
from quadavoid_app.core._compile import borrow, jit  # noqa: E402
from quadavoid_app.core.geometry import norm_above, wrap  # noqa: E402
from quadavoid_app.core.guidance import guidance  # noqa: E402
from quadavoid_app.core.guidance.escape import follow  # noqa: E402
from quadavoid_app.core.guidance.laws import LAW_APF, LAW_RELATIVE, LAW_VO, law  # noqa: E402
from quadavoid_app.core.guidance.modes import decide  # noqa: E402
from quadavoid_app.core.guidance.monitor import check_arrival, check_contact, check_stuck  # noqa: E402
from quadavoid_app.core.guidance.motion import move_obstacles  # noqa: E402
from quadavoid_app.core.guidance.perceive import COURSE_MIN_SPEED, perceive  # noqa: E402
from quadavoid_app.core.guidance.shaping import shape  # noqa: E402
from quadavoid_app.core.kernel import guidance_scratch  # noqa: E402

STAGES = ("state and bearings", "move, perceive", "contact", "mode machine", "law", "shaping",
          "stuck")
"""The stages of a quiet update (no readouts published), in the pipeline's order."""


@jit
def _updates(skip_far, upto, calls, X, CF, CI, P, TGT, OBS, NOBS, TRI, OI, OF, EV, t, scratch_f,
             scratch_i):
    """``calls`` updates of every vehicle at t: the pipeline's (``upto`` < 0), or the one
    cut short after stage ``upto`` (:func:`_cut`, far skipped)."""
    _updates_borrowed(skip_far, upto, calls, borrow(X), borrow(CF), borrow(CI), borrow(P),
                      borrow(TGT), borrow(OBS), borrow(NOBS), borrow(TRI), borrow(OI), borrow(OF), borrow(EV),
                      t, borrow(scratch_f), borrow(scratch_i))


@jit
def _updates_borrowed(skip_far, upto, calls, X, CF, CI, P, TGT, OBS, NOBS, TRI, OI, OF, EV, t,
                      scratch_f, scratch_i):
    for _ in range(calls):
        for i in range(X.shape[0]):
            if upto < 0:
                guidance(X, CF, CI, P, TGT, OBS, OBS, NOBS, TRI, OI, OF, EV, i, t, skip_far, scratch_f,
                         scratch_i)
            else:
                _cut(upto, X, CF, CI, P, TGT, OBS, NOBS, TRI, OI, OF, EV, i, t, scratch_f, scratch_i)


@jit
def _cut(upto, X, CF, CI, P, TGT, OBS, NOBS, TRI, OI, OF, EV, i, t, scratch_f, scratch_i):
    """:func:`quadavoid_app.core.guidance.pipeline.guidance` with ``quiet``, cut short
    after stage ``upto`` (0 .. len(STAGES) - 1 of STAGES; the last: uncut). A cut update
    writes what it has into CF_OMEGA, so that nothing before the cut is left unused."""
    px = X[i, L.X_X]
    py = X[i, L.X_Y]
    pz = X[i, L.X_Z]
    vx = X[i, L.X_VX]
    vy = X[i, L.X_VY]
    psi_m = wrap(X[i, L.X_PSI])
    CF[i, L.CF_PSI_M] = psi_m
    m = NOBS[i]
    d_t = math.hypot(TGT[i, 0] - px, TGT[i, 1] - py)
    d_reach = max(d_t, abs(TGT[i, 2] - pz))
    kind = int(P[i, L.P_LAW])
    moving = norm_above(vx, vy, COURSE_MIN_SPEED)
    psi_c = math.atan2(vy, vx) if moving else psi_m
    if upto == 0:
        CF[i, L.CF_OMEGA] = psi_c + d_reach
        return
    move_obstacles(OBS, NOBS, i, t)
    n_groups, threat = perceive(CI, P, OBS, NOBS, OI, OF, EV, i, t, px, py, pz, psi_m, psi_c,
                                moving, d_t, kind == LAW_RELATIVE, vx, vy, True,
                                scratch_f, scratch_i, pz, pz, 0.0)
    if upto == 1:
        CF[i, L.CF_OMEGA] = n_groups + threat
        return
    check_contact(CF, CI, P, OBS, TRI, OI, OF, EV, i, t, m, px, py, pz)
    if upto == 2:
        CF[i, L.CF_OMEGA] = n_groups + threat
        return
    if kind == LAW_APF or kind == LAW_VO:
        mode = CI[i, L.CI_MODE]
        if (mode == L.MODE_AVOID or mode == L.MODE_COAST or mode == L.MODE_APPROACH
                or mode == L.MODE_FOLLOW):
            mode = L.MODE_CRUISE
        mode = check_arrival(CF, CI, P, EV, i, t, mode, d_reach, vx, vy)
        track = -1
        side = 0
    else:
        mode, track, side = decide(CF, CI, P, TGT, OBS, OI, OF, EV, i, t, m, px, py, psi_m,
                                   threat, n_groups, d_reach, vx, vy, scratch_f, scratch_i)
    if upto == 3:
        CF[i, L.CF_OMEGA] = mode + track + side
        return
    if mode == L.MODE_FOLLOW:
        v_cmd, omega, along_heading, vx_sp, vy_sp = follow(CF, P, OF, i, m, px, py, psi_m,
                                                           scratch_i)
    else:
        v_cmd, omega, along_heading, vx_sp, vy_sp = law(
            kind, X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side,
            n_groups, d_t, scratch_f, scratch_i)
    if upto == 4:
        CF[i, L.CF_OMEGA] = v_cmd + omega + vx_sp + vy_sp + along_heading
        return
    edge_tracking = mode == L.MODE_AVOID or mode == L.MODE_COAST
    shape(CF, P, OBS, OF, i, m, psi_m, moving, track, edge_tracking,
          kind == LAW_RELATIVE, vx, vy, v_cmd, omega, along_heading, vx_sp, vy_sp, scratch_f,
          scratch_i)
    if upto == 5:
        return
    check_stuck(CF, CI, P, OBS, EV, i, t, m, mode, px, py, vx, vy, psi_m, d_reach)
    CI[i, L.CI_MODE] = mode
    CI[i, L.CI_TRACK] = track
    CI[i, L.CI_SIDE] = side


def _flown(workload: str, n: int, steps: int):
    """A block of ``workload`` flown ``steps`` steps (no log): its state and time."""
    fleet = Fleet([r.scenario for r in runs_for(workload, n)], halt=False, log=False, lockstep=True)
    fleet.advance(steps)
    t = float(fleet.CI[0, L.CI_STEP]) * float(fleet.P[0, L.P_DT])
    state = (fleet.X, fleet.CF, fleet.CI, fleet.P, fleet.TGT, fleet.OBS, fleet.NOBS, fleet.TRI, fleet.OI,
             fleet.OF, fleet.EV)
    return fleet, state, t


def stage_ns(workload: str, n: int, at: float, calls: int, repeats: int) -> list[float]:
    """Cumulative CPU ns per update of the cut updates (see STAGES), at ``at`` [s] of the flight."""
    fleet, state, t = _flown(workload, n, int(round(at / float(fleet_dt(workload)))))
    uncut = [a.copy() for a in state]
    cut = [a.copy() for a in state]
    _updates(True, -1, 3, *uncut, t, *guidance_scratch(fleet.OBS))
    _updates(True, len(STAGES) - 1, 3, *cut, t, *guidance_scratch(fleet.OBS))
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(uncut, cut, strict=True)), \
        "the cut copy of the pipeline is not the pipeline"
    best = [math.inf] * len(STAGES)
    for _ in range(repeats):
        for upto in range(len(STAGES)):
            arrays = [a.copy() for a in state]
            scratch = guidance_scratch(fleet.OBS)
            _updates(True, upto, 2, *arrays, t, *scratch)
            c0 = time.thread_time()
            _updates(True, upto, calls, *arrays, t, *scratch)
            best[upto] = min(best[upto], time.thread_time() - c0)
    return [1e9 * s / (calls * n) for s in best]


def fleet_dt(workload: str) -> float:
    return runs_for(workload, 1)[0].scenario.sim.dt


def per_update_ns(workload: str, n: int, calls: int, repeats: int) -> dict[bool, float]:
    fleet, state, t = _flown(workload, n, 5000)
    best = {True: float("inf"), False: float("inf")}
    for _ in range(repeats):
        for skip in (False, True):
            arrays = [a.copy() for a in state]
            scratch = guidance_scratch(fleet.OBS)
            _updates(skip, -1, 2, *arrays, t, *scratch)  # the first measurements: where the bounds start
            c0 = time.thread_time()
            _updates(skip, -1, calls, *arrays, t, *scratch)
            best[skip] = min(best[skip], time.thread_time() - c0)
    return {skip: 1e9 * s / (calls * n) for skip, s in best.items()}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workloads", default=",".join(ALL_WORKLOADS))
    p.add_argument("--vehicles", type=int, default=128)
    p.add_argument("--calls", type=int, default=50, help="updates of each vehicle per timing")
    p.add_argument("--repeats", type=int, default=8)
    p.add_argument("--stages", action="store_true", help="split a batch's update by stage")
    p.add_argument("--at", default="2,5,8", help="with --stages: times of the flight [s]")
    args = p.parse_args()
    print(header())
    if args.stages:
        stage_rows = []
        print(f"{'workload':<8} {'at [s]':>6} " + " ".join(f"{s:>{max(9, len(s))}}" for s in STAGES)
              + f" {'all':>6}   (CPU ns per update, each stage's share)")
        for workload in [w.strip() for w in args.workloads.split(",") if w.strip()]:
            for at in [float(a) for a in args.at.split(",")]:
                ns = stage_ns(workload, args.vehicles, at, args.calls, args.repeats)
                shares = [ns[0]] + [b - a for a, b in zip(ns, ns[1:], strict=False)]
                print(f"{workload:<8} {at:>6.1f} "
                      + " ".join(f"{v:>{max(9, len(s))}.0f}" for v, s in zip(shares, STAGES, strict=True))
                      + f" {ns[-1]:>6.0f}", flush=True)
                stage_rows.append({"workload": workload, "at [s]": at,
                                   **{f"{s} [ns]": round(v) for v, s in zip(shares, STAGES, strict=True)},
                                   "all [ns]": round(ns[-1])})
        print(f"load average after: {load()}")
        print(f"written: {record('guidance-stages', stage_rows)}")
        return 0
    print(f"{'workload':<8} {'all measured [ns]':>18} {'far skipped [ns]':>17} {'ratio':>6}")
    rows = []
    for workload in [w.strip() for w in args.workloads.split(",") if w.strip()]:
        ns = per_update_ns(workload, args.vehicles, args.calls, args.repeats)
        print(f"{workload:<8} {ns[False]:>18.0f} {ns[True]:>17.0f} {ns[True] / ns[False]:>6.2f}",
              flush=True)
        rows.append({"workload": workload, "every obstacle measured [ns]": round(ns[False]),
                     "far ones skipped [ns]": round(ns[True]), "ratio": round(ns[True] / ns[False], 2)})
    print(f"load average after: {load()}")
    print(f"written: {record('guidance', rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
