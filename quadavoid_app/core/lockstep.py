"""The lockstep batch path: the vehicles of a block advance together in time.

:func:`.kernel.advance` flies one vehicle after another, each through its
own time loop: nothing there for LLVM to vectorise. Here up to ``LANES``
vehicles sit side by side in a lane buffer, one row per variable (state,
controller, parameters, target height) and one column per vehicle, and each
physics step is a loop over the lanes calling :func:`.inner_loop.physics_step`,
which compiles to packed instructions (4 or 8 vehicles per instruction).

Everything else is the single-run code, per vehicle and at its own rate:
when a vehicle's guidance update or sample is due, its state is written back
to the fleet's arrays, :func:`.kernel.updates_due` runs the same guidance
and logging as a single run, and the new set points are read into its lane.
A vehicle that halts or has used its steps leaves its lane at once; the next
waiting vehicle takes the lane, or the last lane moves into it, so the loop
always covers just the vehicles in flight. Between two such points the lanes
are not looked at: the block flies as many steps as none of them needs
looking at (:func:`run_ahead`: the next update or sample, the steps allowed,
the timeout, a waiting vehicle's turn), and its counters move once for them.
The result is the fleet's arrays exactly as :func:`.kernel.advance` leaves them.

Aliasing: every array access in the lane loop is into the one lane buffer at
``row * LANES + lane`` with ``LANES`` a compile-time constant, so LLVM can see
that two rows never overlap within a loop and vectorises without runtime
checks or any compiler flag. ``tests/core/test_lockstep.py`` checks the generated
code for packed instructions. Obstacles move inside the guidance update
(:mod:`.guidance.motion`), so a block with moving obstacles takes the same path.
"""

from __future__ import annotations

import math

import numpy as np

from ._compile import borrow, jit
from .inner_loop import CF_PHYSICS_IN, CF_PHYSICS_OUT, physics_step
from .kernel import guidance_scratch, next_phase, time_out, updates_due
from .layout import (
    CF_TRAIL,
    CI_OUTCOME,
    CI_STEP,
    N_P,
    N_X,
    OUT_NONE,
    P_CTRL_EVERY,
    P_HALT,
    P_LOG_EVERY,
    P_NSTEPS,
)

__all__ = ["LANES", "advance_lockstep", "physics_lanes", "run_ahead", "ROW_X", "ROW_CF", "ROW_P", "ROW_TZ",
           "N_ROWS", "packed_instructions", "reference_counts"]

LANES = 32
"""Vehicles in flight side by side in one thread (a multiple of 8; the rows
used by a step, about 60 of 32 lanes, stay in the first-level cache)."""

ROW_X = 0
"""First row of the state (``N_X`` rows, :mod:`.layout` order)."""
ROW_CF = ROW_X + N_X
"""First row of the controller floats (``CF_TRAIL`` rows: the trail, the guidance's
alone, stays in the fleet's arrays, which keeps the lane buffer small)."""
ROW_P = ROW_CF + CF_TRAIL
assert max(CF_PHYSICS_IN + CF_PHYSICS_OUT) < CF_TRAIL
"""First row of the parameters (``N_P`` rows)."""
ROW_TZ = ROW_P + N_P
"""Target height [m]."""
N_ROWS = ROW_TZ + 1


@jit
def physics_lanes(buf, n):
    """One physics step of the vehicles in lanes 0 .. n-1 of the lane buffer."""
    for lane in range(n):
        physics_step(buf, ROW_X * LANES + lane, buf, ROW_CF * LANES + lane,
                     buf, ROW_P * LANES + lane, LANES, buf[ROW_TZ * LANES + lane])


@jit
def _load_lane(buf, lane, X, CF, P, TGT, i):
    for k in range(N_X):
        buf[(ROW_X + k) * LANES + lane] = X[i, k]
    for k in range(CF_TRAIL):
        buf[(ROW_CF + k) * LANES + lane] = CF[i, k]
    for k in range(N_P):
        buf[(ROW_P + k) * LANES + lane] = P[i, k]
    buf[ROW_TZ * LANES + lane] = TGT[i, 2]


@jit
def _store_lane(buf, lane, X, CF, i):
    """The lane's state and what the physics wrote, back into the fleet's rows."""
    for k in range(N_X):
        X[i, k] = buf[(ROW_X + k) * LANES + lane]
    for c in CF_PHYSICS_OUT:
        CF[i, c] = buf[(ROW_CF + c) * LANES + lane]


@jit
def _load_setpoints(buf, lane, CF, i):
    for c in CF_PHYSICS_IN:
        buf[(ROW_CF + c) * LANES + lane] = CF[i, c]


@jit
def _move_lane(buf, src, dst):
    for r in range(N_ROWS):
        buf[r * LANES + dst] = buf[r * LANES + src]


@jit
def advance_lockstep(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, scratch_f, scratch_i,
                     n_steps):
    """Advance every vehicle by up to ``n_steps`` physics steps, ``LANES`` at a time.

    The same contract and the same results as :func:`.kernel.advance`.
    """
    _borrowed(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, n_steps,
              np.zeros(N_ROWS * LANES), np.zeros((7, LANES), dtype=np.int64), scratch_f,
              scratch_i)


@jit
def _borrowed(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, n_steps, buf, lanes, scratch_f,
              scratch_i):
    # every array borrowed (no reference counts below; see _compile.borrow): each is an
    # argument, held by the caller until this call returns
    _advance_lanes(borrow(X), borrow(CF), borrow(CI), borrow(P), borrow(TGT), borrow(OBS), borrow(OBE),
                   borrow(NOBS), borrow(TRI), borrow(OI), borrow(OF), borrow(EV), borrow(LG), borrow(LD),
                   n_steps, borrow(buf), borrow(lanes), borrow(scratch_f), borrow(scratch_i))


@jit
def _advance_lanes(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, n_steps, buf, lanes,
                   scratch_f, scratch_i):
    n = X.shape[0]
    vehicle = lanes[0]  # fleet row in each lane
    left = lanes[1]  # steps still allowed in this call
    step = lanes[2]
    ctrl_phase = lanes[3]
    log_phase = lanes[4]
    ctrl_every = lanes[5]
    log_every = lanes[6]
    waiting = 0  # next fleet row to take a lane
    active = 0  # lanes in flight: 0 .. active-1
    clock = 0  # steps of the block so far
    while True:
        lane = 0
        join_in = 0  # steps until the waiting vehicle is due with the block (0: none can join)
        while lane < LANES:
            if lane >= active:
                # an empty lane: the next waiting vehicle that has something to do
                while waiting < n and (n_steps <= 0 or (P[waiting, P_HALT] != 0.0
                                                        and CI[waiting, CI_OUTCOME] != OUT_NONE)):
                    waiting += 1
                if waiting == n:
                    break
                # it takes the lane when its guidance is due with the others' (its step and
                # the block's clock alike modulo its period): the updates of the block then
                # run one after another, every tenth step, their code and data warm, instead
                # of one or two at every step between the physics. Vehicles leave at an
                # update, so one waits only where periods differ or a slice began mid-period.
                due_in = (CI[waiting, CI_STEP] - clock) % int(P[waiting, P_CTRL_EVERY])
                if due_in != 0:
                    if active > 0:
                        join_in = due_in
                        break
                    clock = CI[waiting, CI_STEP]  # nobody in flight: the clock is its
                i = waiting
                waiting += 1
                _load_lane(buf, lane, X, CF, P, TGT, i)
                vehicle[lane] = i
                left[lane] = n_steps
                step[lane] = CI[i, CI_STEP]
                ctrl_every[lane] = int(P[i, P_CTRL_EVERY])
                log_every[lane] = int(P[i, P_LOG_EVERY])
                ctrl_phase[lane] = step[lane] % ctrl_every[lane]
                log_phase[lane] = step[lane] % log_every[lane]
                active += 1
            i = vehicle[lane]
            go = left[lane] > 0 and not (P[i, P_HALT] != 0.0 and CI[i, CI_OUTCOME] != OUT_NONE)
            synced = False
            if go and (ctrl_phase[lane] == 0 or log_phase[lane] == 0):
                _store_lane(buf, lane, X, CF, i)
                synced = True
                go = updates_due(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, i, step[lane],
                                 ctrl_phase[lane], log_phase[lane], scratch_f, scratch_i)
                if go:
                    _load_setpoints(buf, lane, CF, i)
            if go:
                lane += 1
                continue
            # the vehicle leaves: its state back to the fleet, the last lane into its place
            if not synced:
                _store_lane(buf, lane, X, CF, i)
            CI[i, CI_STEP] = step[lane]
            active -= 1
            if lane != active:
                _move_lane(buf, active, lane)
                vehicle[lane] = vehicle[active]
                left[lane] = left[active]
                step[lane] = step[active]
                ctrl_phase[lane] = ctrl_phase[active]
                log_phase[lane] = log_phase[active]
                ctrl_every[lane] = ctrl_every[active]
                log_every[lane] = log_every[active]
            # the same lane index is looked at again: it holds another vehicle now
        if active == 0:
            break
        # Nothing above has anything to do before the next of these steps, for any lane: an
        # update or a sample due, the steps allowed used up, the timeout, a waiting vehicle
        # due. Those steps are flown at once, the bookkeeping done once for them: the same
        # steps, updates, arrivals and departures as looking at every lane after every step.
        k = run_ahead(active, left, step, ctrl_phase, log_phase, ctrl_every, log_every,
                      vehicle, CI, P, join_in)
        for _ in range(k):
            physics_lanes(buf, active)
        clock += k
        for lane in range(active):
            step[lane] += k
            left[lane] -= k
            ctrl_phase[lane] = next_phase(ctrl_phase[lane] + k - 1, ctrl_every[lane])
            log_phase[lane] = next_phase(log_phase[lane] + k - 1, log_every[lane])
            i = vehicle[lane]
            if step[lane] >= P[i, P_NSTEPS] and CI[i, CI_OUTCOME] == OUT_NONE:
                _store_lane(buf, lane, X, CF, i)  # the timeout's sample reads the state
                time_out(X, CF, CI, P, LG, LD, OF, NOBS, i, step[lane])


@jit
def run_ahead(active, left, step, ctrl_phase, log_phase, ctrl_every, log_every, vehicle, CI, P,
              join_in):
    """Physics steps the lanes 0 .. active-1 can fly before any of them needs looking at:
    the fewest, over the lanes, of the steps still allowed, the steps to its next update
    and sample (its phases reach 0 again), and, while it has no outcome, the steps to its
    timeout (its step reaching P_NSTEPS, an integer); and ``join_in`` when it is positive.
    At least 1: lanes in flight have steps left, and the phases are below their periods."""
    k = join_in if join_in > 0 else left[0]
    for lane in range(active):
        k = min(k, left[lane], ctrl_every[lane] - ctrl_phase[lane],
                log_every[lane] - log_phase[lane])
        i = vehicle[lane]
        if CI[i, CI_OUTCOME] == OUT_NONE:
            # the timeout is looked for after every step: the first step at which
            # step >= P_NSTEPS, and at once when it is already reached
            k = min(k, max(1, int(math.ceil(P[i, P_NSTEPS] - step[lane]))))
    return k


def packed_instructions() -> tuple[int, int]:
    """(packed, scalar) double-precision arithmetic instructions in the compiled lane loop.

    Compiles :func:`physics_lanes` afresh (code loaded from numba's cache cannot
    be inspected) and counts ``v...pd`` on ymm or zmm registers against
    ``v...sd``: a vectorised loop has hundreds of the former. Takes a few seconds.
    """
    import re

    import numba

    fresh = numba.njit(error_model="numpy")(getattr(physics_lanes, "py_func", physics_lanes))
    fresh(np.zeros(N_ROWS * LANES), 0)
    asm = fresh.inspect_asm(fresh.signatures[0])
    arith = r"(?:add|sub|mul|div|sqrt|fmadd\w*|fmsub\w*|fnmadd\w*|fnmsub\w*|max|min|round\w*)"
    packed = len(re.findall(rf"\bv{arith}pd\s+[^\n]*%[yz]mm", asm))
    scalar = len(re.findall(rf"\bv{arith}sd\s", asm))
    return packed, scalar


def reference_counts() -> int:
    """Reference counts (``NRT_incref`` calls) left in the compiled :func:`advance_lockstep`.

    Compiles it afresh on a small fleet's arrays and counts the calls in its
    optimised code: with every array borrowed (:func:`._compile.borrow`) only
    the function's own, on its arguments and allocations, are left, none in the
    time loop's guidance. Takes some seconds.
    """
    import re

    import numba

    from .layout import N_CF, N_CI, N_EV, N_LG, N_OB, N_OF, N_OI

    fresh = numba.njit(error_model="numpy", nogil=True)(
        getattr(advance_lockstep, "py_func", advance_lockstep))
    i64 = np.int64
    OBS = np.zeros((1, 1, N_OB))
    fresh(np.zeros((1, N_X)), np.zeros((1, N_CF)), np.zeros((1, N_CI), dtype=i64),
          np.zeros((1, N_P)), np.zeros((1, 3)), OBS, OBS, np.zeros(1, dtype=i64), np.zeros((0, 9)),
          np.zeros((1, 1, N_OI), dtype=i64), np.zeros((1, 1, N_OF)), np.zeros((1, 1, N_EV)),
          np.zeros((1, 1, N_LG)), np.zeros((1, 1, 1)), *guidance_scratch(OBS), 0)
    return len(re.findall(r"call void @NRT_incref", fresh.inspect_llvm(fresh.signatures[0])))
