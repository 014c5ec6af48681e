"""The time loop: dynamics, inner loop and the guidance, one implementation.

Everything here works on the plain arrays of :mod:`.layout`, one row per
vehicle, and is compiled by numba (:mod:`._compile`). Single runs, the live
session and batches of thousands of vehicles all call :func:`advance`.

Conventions: world frame x east, y north, z up; headings counter-clockwise
from +x in [rad], wrapped to (-pi, pi]; omega > 0 turns left. Obstacle
geometry is planar (eq. 13 uses x and y only).
"""

from __future__ import annotations

import math

import numpy as np

from ._compile import jit, jit_fastmath
from .geometry import wrap
from .guidance import guidance as _guidance
from .guidance import observe
from .guidance.events import set_outcome as _set_outcome
from .guidance.perceive import N_SF, N_SI
from .layout import (
    CF_AFFX,
    CF_AFFY,
    CF_ALPHA,
    CF_BETA,
    CF_CLEAR,
    CF_E,
    CF_FOCUS_DT,
    CF_IVX,
    CF_IVY,
    CF_IVZ,
    CF_OMEGA,
    CF_PATH,
    CF_PSI_CMD,
    CF_PSI_M,
    CF_SPEED_CMD,
    CF_VSPX,
    CF_VSPY,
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
    OF_DT,
    OUT_NONE,
    OUT_TIMEOUT,
    P_A_PHI,
    P_A_PSI,
    P_A_TH,
    P_B,
    P_CTRL_EVERY,
    P_D,
    P_DT,
    P_G,
    P_G_PHI,
    P_G_TH,
    P_HALT,
    P_INV_M,
    P_IX,
    P_IY,
    P_IZ,
    P_KICLIMB,
    P_KIV,
    P_KPALT,
    P_KPATT,
    P_KPCLIMB,
    P_KPRATE,
    P_KPV,
    P_KPYAW,
    P_KPYAWRATE,
    P_L,
    P_LOG_EVERY,
    P_MASS,
    P_MAXCLIMB,
    P_MAXU4,
    P_NSTEPS,
    P_TAN_TILT,
    P_U_PHI,
    P_U_PSI,
    P_U_TH,
    P_WMAX,
    P_WMAXYAW,
    P_WMIN,
    X_DPHI,
    X_DPSI,
    X_DTHETA,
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

__all__ = ["advance", "observe", "wrap"]

# ----------------------------------------------------------------------------
# Dynamics (eqs. 1-2)
# ----------------------------------------------------------------------------


@jit_fastmath
def _deriv(s, cphi, sphi, cth, sth, cpsi, spsi, u1, u2, u3, u4, om, P, i, out):
    """Time derivative of the 12-state of eq. 1 with inputs held (zero-order hold),
    given the cosines and sines of the state's Euler angles.

    The inertia ratios (Iy - Iz)/Ix, Jr/Ix, l/Ix, ... come precomputed in P.
    """
    dphi = s[X_DPHI]
    dth = s[X_DTHETA]
    dpsi = s[X_DPSI]
    f = u1 * P[i, P_INV_M]
    out[X_X] = s[X_VX]
    out[X_Y] = s[X_VY]
    out[X_Z] = s[X_VZ]
    out[X_VX] = (cphi * sth * cpsi + sphi * spsi) * f
    out[X_VY] = (cphi * sth * spsi - sphi * cpsi) * f
    out[X_VZ] = -P[i, P_G] + cphi * cth * f
    out[X_PHI] = dphi
    out[X_THETA] = dth
    out[X_PSI] = dpsi
    out[X_DPHI] = dth * dpsi * P[i, P_A_PHI] - P[i, P_G_PHI] * dth * om + P[i, P_U_PHI] * u2
    out[X_DTHETA] = dphi * dpsi * P[i, P_A_TH] + P[i, P_G_TH] * dphi * om + P[i, P_U_TH] * u3
    out[X_DPSI] = dphi * dth * P[i, P_A_PSI] + P[i, P_U_PSI] * u4


@jit_fastmath
def _rotate(c0, s0, d):
    """(cos, sin) of a + d from (cos a, sin a), for the small step d [rad] of a
    Runge-Kutta stage (dt times a rate: a milliradian or so). The series is exact
    to rounding for |d| < 0.05 (error below d^8/40320) and spares three quarters
    of the integrator's trigonometry."""
    d2 = d * d
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)))
    sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0))))
    return c0 * cd - s0 * sd, s0 * cd + c0 * sd


@jit_fastmath
def _rk4(X, i, u1, u2, u3, u4, om, P, dt, k, tmp):
    """One classical Runge-Kutta step of eq. 1 for vehicle i (k: (4, 12), tmp: (12,)).

    RK4 because eq. 1 is smooth and non-stiff at 1 kHz and the inputs are held
    over the step: fourth order keeps the integration error orders of magnitude
    below the controller's own effects for four derivative evaluations, where
    an adaptive or implicit method would buy nothing.
    """
    s = X[i]
    c_phi = math.cos(s[X_PHI])
    s_phi = math.sin(s[X_PHI])
    c_th = math.cos(s[X_THETA])
    s_th = math.sin(s[X_THETA])
    c_psi = math.cos(s[X_PSI])
    s_psi = math.sin(s[X_PSI])
    _deriv(s, c_phi, s_phi, c_th, s_th, c_psi, s_psi, u1, u2, u3, u4, om, P, i, k[0])
    for stage in range(1, 4):
        h = dt if stage == 3 else 0.5 * dt
        prev = k[stage - 1]
        for n in range(12):
            tmp[n] = s[n] + h * prev[n]
        cp, sp = _rotate(c_phi, s_phi, h * prev[X_PHI])
        ct, st = _rotate(c_th, s_th, h * prev[X_THETA])
        cs, ss = _rotate(c_psi, s_psi, h * prev[X_PSI])
        _deriv(tmp, cp, sp, ct, st, cs, ss, u1, u2, u3, u4, om, P, i, k[stage])
    sixth = dt * (1.0 / 6.0)
    for n in range(12):
        s[n] += sixth * (k[0, n] + 2.0 * k[1, n] + 2.0 * k[2, n] + k[3, n])


@jit
def _inner_loop(X, CF, P, TGT, i, dt):
    """Cascaded PID (velocity -> attitude -> rate, altitude, yaw) and rotor mixing (eq. 2).

    Returns (U1 [N], U2 [N], U3 [N], U4 [N m], Omega [rad/s]) after the rotor
    speeds are clipped to the motors' range; the rotor speeds go to CF.
    """
    m = P[i, P_MASS]
    g = P[i, P_G]
    phi = X[i, X_PHI]
    th = X[i, X_THETA]
    psi = X[i, X_PSI]

    # altitude: P on height -> climb rate set point, PI on climb rate
    vz_sp = P[i, P_KPALT] * (TGT[i, 2] - X[i, X_Z])
    vz_sp = min(P[i, P_MAXCLIMB], max(-P[i, P_MAXCLIMB], vz_sp))
    evz = vz_sp - X[i, X_VZ]
    CF[i, CF_IVZ] = min(2.0, max(-2.0, CF[i, CF_IVZ] + evz * dt))
    az = P[i, P_KPCLIMB] * evz + P[i, P_KICLIMB] * CF[i, CF_IVZ]
    az = min(0.5 * g, max(-0.5 * g, az))

    # horizontal velocity: PI -> acceleration set point, limited by the tilt
    evx = CF[i, CF_VSPX] - X[i, X_VX]
    evy = CF[i, CF_VSPY] - X[i, X_VY]
    CF[i, CF_IVX] = min(2.0, max(-2.0, CF[i, CF_IVX] + evx * dt))
    CF[i, CF_IVY] = min(2.0, max(-2.0, CF[i, CF_IVY] + evy * dt))
    ax = CF[i, CF_AFFX] + P[i, P_KPV] * evx + P[i, P_KIV] * CF[i, CF_IVX]
    ay = CF[i, CF_AFFY] + P[i, P_KPV] * evy + P[i, P_KIV] * CF[i, CF_IVY]
    a_max = (g + az) * P[i, P_TAN_TILT]
    a_h = math.hypot(ax, ay)
    if a_h > a_max:
        ax *= a_max / a_h
        ay *= a_max / a_h

    # invert the translational part of eq. 1 for roll and pitch set points
    cpsi = math.cos(psi)
    spsi = math.sin(psi)
    a_fwd = ax * cpsi + ay * spsi
    a_left = -ax * spsi + ay * cpsi
    vert = g + az
    thrust = math.sqrt(a_fwd * a_fwd + a_left * a_left + vert * vert)
    phi_sp = math.asin(min(1.0, max(-1.0, -a_left / thrust)))
    th_sp = math.atan2(a_fwd, vert)

    # attitude P -> rate set point -> rate P -> torque inputs
    p_sp = P[i, P_KPATT] * (phi_sp - phi)
    q_sp = P[i, P_KPATT] * (th_sp - th)
    u2 = P[i, P_IX] / P[i, P_L] * P[i, P_KPRATE] * (p_sp - X[i, X_DPHI])
    u3 = P[i, P_IY] / P[i, P_L] * P[i, P_KPRATE] * (q_sp - X[i, X_DTHETA])
    r_sp = CF[i, CF_OMEGA] + P[i, P_KPYAW] * wrap(CF[i, CF_PSI_CMD] - psi)
    r_sp = min(P[i, P_WMAXYAW], max(-P[i, P_WMAXYAW], r_sp))
    u4 = P[i, P_IZ] * P[i, P_KPYAWRATE] * (r_sp - X[i, X_DPSI])
    u4 = min(P[i, P_MAXU4], max(-P[i, P_MAXU4], u4))
    u1 = m * vert / max(0.5, math.cos(phi) * math.cos(th))

    # eq. 2 inverted: squared rotor speeds, clipped to the motors' range
    b = P[i, P_B]
    d = P[i, P_D]
    A = u1 / b
    B = u2 / b
    C = u3 / b
    D = u4 / d
    wmin2 = P[i, P_WMIN] * P[i, P_WMIN]
    wmax2 = P[i, P_WMAX] * P[i, P_WMAX]
    s1 = min(wmax2, max(wmin2, 0.25 * (A - D) - 0.5 * C))
    s3 = min(wmax2, max(wmin2, 0.25 * (A - D) + 0.5 * C))
    s2 = min(wmax2, max(wmin2, 0.25 * (A + D) - 0.5 * B))
    s4 = min(wmax2, max(wmin2, 0.25 * (A + D) + 0.5 * B))
    w1 = math.sqrt(s1)
    w2 = math.sqrt(s2)
    w3 = math.sqrt(s3)
    w4 = math.sqrt(s4)
    CF[i, CF_W1] = w1
    CF[i, CF_W2] = w2
    CF[i, CF_W3] = w3
    CF[i, CF_W4] = w4
    return (
        b * (s1 + s2 + s3 + s4),
        b * (s4 - s2),
        b * (s3 - s1),
        d * (s2 + s4 - s1 - s3),
        w2 + w4 - w1 - w3,
    )


@jit
def _log(X, CF, CI, LG, LD, OF, NOBS, i, t):
    n = CI[i, CI_NLOG]
    if n >= LG.shape[1]:
        CI[i, CI_LOG_LOST] += 1
        return
    row = LG[i, n]
    row[LG_T] = t
    row[LG_X] = X[i, X_X]
    row[LG_Y] = X[i, X_Y]
    row[LG_Z] = X[i, X_Z]
    row[LG_VX] = X[i, X_VX]
    row[LG_VY] = X[i, X_VY]
    row[LG_VZ] = X[i, X_VZ]
    row[LG_ROLL] = X[i, X_PHI]
    row[LG_PITCH] = X[i, X_THETA]
    row[LG_YAW] = wrap(X[i, X_PSI])
    row[LG_SPEED] = math.hypot(X[i, X_VX], X[i, X_VY])
    row[LG_YAW_RATE] = X[i, X_DPSI]
    row[LG_MODE] = CI[i, CI_MODE]
    row[LG_OBSTACLE] = CI[i, CI_FOCUS]
    row[LG_ALPHA] = CF[i, CF_ALPHA]
    row[LG_BETA] = CF[i, CF_BETA]
    row[LG_E] = CF[i, CF_E]
    row[LG_CLEARANCE] = CF[i, CF_CLEAR]
    row[LG_OMEGA_CMD] = CF[i, CF_OMEGA]
    row[LG_SPEED_CMD] = CF[i, CF_SPEED_CMD]
    row[LG_DT] = CF[i, CF_FOCUS_DT]
    row[LG_HEADING] = CF[i, CF_PSI_M]
    row[LG_W1] = CF[i, CF_W1]
    row[LG_W2] = CF[i, CF_W2]
    row[LG_W3] = CF[i, CF_W3]
    row[LG_W4] = CF[i, CF_W4]
    if LD.shape[1] > n:
        for j in range(min(NOBS[i], LD.shape[2])):
            LD[i, n, j] = OF[i, j, OF_DT]
    CI[i, CI_NLOG] = n + 1


@jit
def _advance_one(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, LG, LD, i, n_steps, k, tmp,
                 scratch_f, scratch_i):
    dt = P[i, P_DT]
    ctrl_every = int(P[i, P_CTRL_EVERY])
    log_every = int(P[i, P_LOG_EVERY])
    n_total = int(P[i, P_NSTEPS])
    halt = P[i, P_HALT] != 0.0
    for _ in range(n_steps):
        if halt and CI[i, CI_OUTCOME] != OUT_NONE:
            break
        step = CI[i, CI_STEP]
        t = step * dt
        if step % ctrl_every == 0:
            _guidance(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, i, t, scratch_f, scratch_i)
        if step % log_every == 0 or (halt and CI[i, CI_OUTCOME] != OUT_NONE):
            _log(X, CF, CI, LG, LD, OF, NOBS, i, t)
        if halt and CI[i, CI_OUTCOME] != OUT_NONE:
            break
        u1, u2, u3, u4, om = _inner_loop(X, CF, P, TGT, i, dt)
        x0 = X[i, X_X]
        y0 = X[i, X_Y]
        z0 = X[i, X_Z]
        _rk4(X, i, u1, u2, u3, u4, om, P, dt, k, tmp)
        CF[i, CF_PATH] += math.sqrt((X[i, X_X] - x0) ** 2 + (X[i, X_Y] - y0) ** 2
                                    + (X[i, X_Z] - z0) ** 2)
        CI[i, CI_STEP] = step + 1
        if step + 1 >= n_total and CI[i, CI_OUTCOME] == OUT_NONE:
            _set_outcome(CF, CI, i, (step + 1) * dt, OUT_TIMEOUT)
            if halt:
                _log(X, CF, CI, LG, LD, OF, NOBS, i, (step + 1) * dt)


@jit
def advance(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, LG, LD, n_steps):
    """Advance every vehicle by up to ``n_steps`` physics steps.

    A vehicle whose parameter ``P_HALT`` is set stops at its first outcome
    (headless runs and batches); otherwise it flies on (the live session).
    Events go to ``EV`` and samples to ``LG``/``LD`` from their counters in
    ``CI``; the caller drains them.
    """
    m_max = max(1, OBS.shape[1])
    k = np.empty((4, 12))
    tmp = np.empty(12)
    scratch_f = np.empty((N_SF, m_max))
    scratch_i = np.zeros((N_SI, m_max), dtype=np.int64)
    for i in range(X.shape[0]):
        _advance_one(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, LG, LD, i, n_steps, k, tmp,
                     scratch_f, scratch_i)
