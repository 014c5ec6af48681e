"""The time loop: at every step the physics (:mod:`.inner_loop`), at its rate the
guidance (:mod:`.guidance`) and the logged sample, one vehicle after another.

Everything here works on the plain arrays of :mod:`.layout`, one row per
vehicle, and is compiled by numba (:mod:`._compile`). Single runs and the live
session call :func:`advance`; batches call :func:`.lockstep.advance_lockstep`,
which flies many vehicles side by side through the same parts.

Conventions: world frame x east, y north, z up; headings counter-clockwise
from +x in [rad], wrapped to (-pi, pi]; omega > 0 turns left. Obstacle
geometry is planar (eq. 13 uses x and y only); moving obstacles are put where
they are at each guidance update, by the guidance itself (:mod:`.guidance.motion`).

numba's on-disk cache checks a function's own file only: after a change to the
guidance alone, a cached :func:`advance` (or :func:`.lockstep.advance_lockstep`)
would still fly the old guidance. Delete the cache (``__pycache__/*.nbi`` and
``*.nbc``) after such a change, or change this file too.
"""

from __future__ import annotations

import math

import numpy as np

from ._compile import borrow, jit
from .geometry import wrap
from .guidance import guidance as _guidance
from .guidance import observe
from .guidance.escape import N_SF_PLAN, N_SI_PLAN, PLAN_CELLS
from .guidance.events import set_outcome as _set_outcome
from .inner_loop import physics_step
from .layout import (
    CF_ALPHA,
    CF_BETA,
    CF_CLEAR,
    CF_E,
    CF_FOCUS_DT,
    CF_OMEGA,
    CF_PSI_M,
    CF_SPEED_CMD,
    CF_W1,
    CF_W2,
    CF_W3,
    CF_W4,
    CI_FOCUS,
    CI_LOG_LOST,
    CI_MODE,
    CI_NLOG,
    CI_OUTCOME,
    CI_STEP,
    LG_ALPHA,
    LG_BETA,
    LG_CLEARANCE,
    LG_DT,
    LG_E,
    LG_HEADING,
    LG_MODE,
    LG_OBSTACLE,
    LG_OMEGA_CMD,
    LG_PITCH,
    LG_ROLL,
    LG_SPEED,
    LG_SPEED_CMD,
    LG_T,
    LG_VX,
    LG_VY,
    LG_VZ,
    LG_W1,
    LG_W2,
    LG_W3,
    LG_W4,
    LG_X,
    LG_Y,
    LG_YAW,
    LG_YAW_RATE,
    LG_Z,
    N_CF,
    N_P,
    N_X,
    OF_DT,
    OUT_NONE,
    OUT_TIMEOUT,
    P_CTRL_EVERY,
    P_DT,
    P_HALT,
    P_LOG_EVERY,
    P_NSTEPS,
    P_WIND,
    X_DPSI,
    X_PHI,
    X_PSI,
    X_THETA,
    X_VX,
    X_VY,
    X_VZ,
    X_X,
    X_Y,
    X_Z,
)
from .wind import gust_update

__all__ = ["advance", "observe", "wrap"]


@jit
def _log(X, CF, CI, LG, LD, OF, NOBS, i, t):
    n = CI[i, CI_NLOG]
    if n >= LG.shape[1]:
        CI[i, CI_LOG_LOST] += 1
        return
    LG[i, n, LG_T] = t
    LG[i, n, LG_X] = X[i, X_X]
    LG[i, n, LG_Y] = X[i, X_Y]
    LG[i, n, LG_Z] = X[i, X_Z]
    LG[i, n, LG_VX] = X[i, X_VX]
    LG[i, n, LG_VY] = X[i, X_VY]
    LG[i, n, LG_VZ] = X[i, X_VZ]
    LG[i, n, LG_ROLL] = X[i, X_PHI]
    LG[i, n, LG_PITCH] = X[i, X_THETA]
    LG[i, n, LG_YAW] = wrap(X[i, X_PSI])
    LG[i, n, LG_SPEED] = math.hypot(X[i, X_VX], X[i, X_VY])
    LG[i, n, LG_YAW_RATE] = X[i, X_DPSI]
    LG[i, n, LG_MODE] = CI[i, CI_MODE]
    LG[i, n, LG_OBSTACLE] = CI[i, CI_FOCUS]
    LG[i, n, LG_ALPHA] = CF[i, CF_ALPHA]
    LG[i, n, LG_BETA] = CF[i, CF_BETA]
    LG[i, n, LG_E] = CF[i, CF_E]
    LG[i, n, LG_CLEARANCE] = CF[i, CF_CLEAR]
    LG[i, n, LG_OMEGA_CMD] = CF[i, CF_OMEGA]
    LG[i, n, LG_SPEED_CMD] = CF[i, CF_SPEED_CMD]
    LG[i, n, LG_DT] = CF[i, CF_FOCUS_DT]
    LG[i, n, LG_HEADING] = CF[i, CF_PSI_M]
    LG[i, n, LG_W1] = CF[i, CF_W1]
    LG[i, n, LG_W2] = CF[i, CF_W2]
    LG[i, n, LG_W3] = CF[i, CF_W3]
    LG[i, n, LG_W4] = CF[i, CF_W4]
    if LD.shape[1] > n:
        for j in range(min(NOBS[i], LD.shape[2])):
            LD[i, n, j] = OF[i, j, OF_DT]
    CI[i, CI_NLOG] = n + 1


@jit
def updates_due(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, i, step, ctrl_phase,
                log_phase, scratch_f, scratch_i):
    """The guidance update and the sample due at ``step`` of vehicle i, before its physics.

    ``ctrl_phase`` and ``log_phase`` are ``step`` modulo the guidance and the
    logging period; the caller calls this when either is 0 (a call passes a
    dozen arrays, and numba counts a reference to each: not at every step).
    Returns False when the vehicle stops here (an outcome it halts at).
    """
    t = step * P[i, P_DT]
    if ctrl_phase == 0 and P[i, P_WIND] != 0.0:
        # the wind over the coming guidance period (held: core/wind.py)
        gust_update(CF, P, i, step // int(P[i, P_CTRL_EVERY]))
    if ctrl_phase == 0:
        # a fleet that logs nothing (batches; the live session logs) is quiet: it skips the
        # obstacles sure to be beyond the sensor and publishes no readouts
        _guidance(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, i, t, LD.shape[1] == 0, scratch_f,
                  scratch_i)
    halted = P[i, P_HALT] != 0.0 and CI[i, CI_OUTCOME] != OUT_NONE
    if log_phase == 0 or halted:
        _log(X, CF, CI, LG, LD, OF, NOBS, i, t)
    return not halted


@jit
def time_out(X, CF, CI, P, LG, LD, OF, NOBS, i, step):
    """Vehicle i has flown its duration at ``step`` without an outcome: timeout."""
    t = step * P[i, P_DT]
    _set_outcome(CF, CI, i, t, OUT_TIMEOUT)
    if P[i, P_HALT] != 0.0:
        _log(X, CF, CI, LG, LD, OF, NOBS, i, t)


@jit
def next_phase(phase, period):
    """``(step + 1) % period`` from ``phase = step % period``, without a division."""
    phase += 1
    return 0 if phase == period else phase


@jit
def _advance_one(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, i, n_steps, scratch_f,
                 scratch_i, Xf, CFf, Pf):
    halt = P[i, P_HALT] != 0.0
    n_total = P[i, P_NSTEPS]
    ctrl_every = int(P[i, P_CTRL_EVERY])
    log_every = int(P[i, P_LOG_EVERY])
    step = CI[i, CI_STEP]
    ctrl_phase = step % ctrl_every
    log_phase = step % log_every
    for _ in range(n_steps):
        if halt and CI[i, CI_OUTCOME] != OUT_NONE:
            break
        if ctrl_phase == 0 or log_phase == 0:
            if not updates_due(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, i, step,
                               ctrl_phase, log_phase, scratch_f, scratch_i):
                break
        physics_step(Xf, i * N_X, CFf, i * N_CF, Pf, i * N_P, 1, TGT[i, 2])
        step += 1
        CI[i, CI_STEP] = step
        ctrl_phase = next_phase(ctrl_phase, ctrl_every)
        log_phase = next_phase(log_phase, log_every)
        if step >= n_total and CI[i, CI_OUTCOME] == OUT_NONE:
            time_out(X, CF, CI, P, LG, LD, OF, NOBS, i, step)


def guidance_scratch(OBS: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scratch arrays of the guidance, sized for the fleet's obstacle slots and, where
    it has obstacles, the escape's plan (:func:`.guidance.escape.plan`).

    Only the columns of the fleet's obstacle slots are zeroed: the plan's cells
    beyond them are written by the plan before it reads them (it sets every cell of
    its grid first; its heap is read only where it has put a cell), so a run that
    never plans pays for no more than the perception's columns. Zeroing all of
    them (about 1.2 MB, with the float rows 2.3 MB) took 0.1 to 0.8 ms a fleet,
    measured: up to a sixth of a paper run's time.
    """
    m_max = max(1, OBS.shape[1])
    width = max(m_max, PLAN_CELLS) if OBS.shape[1] > 0 else m_max
    scratch_i = np.empty((N_SI_PLAN, width), dtype=np.int64)
    scratch_i[:, :m_max] = 0
    return np.empty((N_SF_PLAN, width)), scratch_i


@jit
def advance(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, scratch_f, scratch_i, n_steps):
    """Advance every vehicle by up to ``n_steps`` physics steps, one vehicle after another.

    A vehicle whose parameter ``P_HALT`` is set stops at its first outcome
    (headless runs and batches); otherwise it flies on (the live session).
    Events go to ``EV`` and samples to ``LG``/``LD`` from their counters in
    ``CI``; the caller drains them. ``scratch_f``, ``scratch_i``: the guidance's
    work rows (:func:`guidance_scratch`), the fleet's, allocated once (the
    escape's plan makes them some MB: the live session calls this once a
    control period).
    """
    # every array borrowed (no reference counts below; see _compile.borrow): the caller
    # holds them until the call returns
    _advance_all(borrow(X), borrow(CF), borrow(CI), borrow(P), borrow(TGT), borrow(OBS), borrow(OBE),
                 borrow(NOBS), borrow(TRI), borrow(OI), borrow(OF), borrow(EV), borrow(LG), borrow(LD),
                 n_steps, borrow(scratch_f), borrow(scratch_i))


@jit
def _advance_all(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, n_steps, scratch_f, scratch_i):
    Xf = X.reshape(X.size)
    CFf = CF.reshape(CF.size)
    Pf = P.reshape(P.size)
    for i in range(X.shape[0]):
        _advance_one(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, i, n_steps, scratch_f,
                     scratch_i, Xf, CFf, Pf)
