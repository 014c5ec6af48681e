"""The one implementation of the dynamics, the inner loop and the guidance law.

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
from .layout import (
    CF_AFFX,
    CF_AFFY,
    CF_ALPHA,
    CF_ARRIVE_T,
    CF_BEST_D,
    CF_BEST_T,
    CF_BETA,
    CF_CLEAR,
    CF_E,
    CF_END_T,
    CF_FOCUS_DT,
    CF_IVX,
    CF_IVY,
    CF_IVZ,
    CF_MIN_CLEAR,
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
    CI_COMPLETED,
    CI_EV_LOST,
    CI_FOCUS,
    CI_LOG_LOST,
    CI_MODE,
    CI_NEV,
    CI_NLOG,
    CI_OUTCOME,
    CI_SIDE,
    CI_STEP,
    CI_TRACK,
    EV_OBSTACLE,
    EV_SIDE,
    EV_T,
    EV_TYPE,
    EV_VALUE,
    EVT_ACTIVATE,
    EVT_ARRIVE,
    EVT_COLLISION,
    EVT_COMPLETE,
    EVT_DETECT,
    EVT_LEAVE_CONE,
    EVT_STUCK,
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
    MODE_APPROACH,
    MODE_ARRIVED,
    MODE_AVOID,
    MODE_COAST,
    MODE_CRUISE,
    OB_R,
    OB_X,
    OB_Y,
    OBS_CLEARED,
    OBS_DETECTED,
    OBS_THREAT,
    OBS_TRACKED,
    OBS_UNSEEN,
    OF_ALPHA,
    OF_BETA,
    OF_DT,
    OF_PSI_MO,
    OF_R,
    OI_CLEARED,
    OI_COLLIDING,
    OI_DETECTED,
    OI_GROUP,
    OI_SIDE_MEM,
    OI_STATE,
    OUT_ARRIVED,
    OUT_COLLIDED,
    OUT_NONE,
    OUT_STUCK,
    OUT_TIMEOUT,
    P_A_PHI,
    P_A_PSI,
    P_A_TH,
    P_ARRR,
    P_ARRV,
    P_B,
    P_BARRIER,
    P_CTRL_EVERY,
    P_D,
    P_DACT,
    P_DDET,
    P_DT,
    P_G,
    P_G_PHI,
    P_G_TH,
    P_GUARD,
    P_HALT,
    P_INV_M,
    P_IX,
    P_IY,
    P_IZ,
    P_K1,
    P_K2,
    P_KICLIMB,
    P_KIV,
    P_KPALT,
    P_KPATT,
    P_KPCLIMB,
    P_KPHEAD,
    P_KPPOS,
    P_KPRATE,
    P_KPV,
    P_KPYAW,
    P_KPYAWRATE,
    P_L,
    P_LOG_EVERY,
    P_MARGIN,
    P_MASS,
    P_MAXACC,
    P_MAXCLIMB,
    P_MAXU4,
    P_NSTEPS,
    P_RMC,
    P_STUCKP,
    P_STUCKW,
    P_TAN_TILT,
    P_U_PHI,
    P_U_PSI,
    P_U_TH,
    P_V0,
    P_VMAX,
    P_WMAX,
    P_WMAXYAW,
    P_WMIN,
    SIDE_LEFT,
    SIDE_RIGHT,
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

PI = math.pi
TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
# Largest acceleration feedforward from the guidance to the velocity loop [m/s^2].
FEEDFORWARD_MAX = 3.0
# A detected obstacle is forgotten (side memory cleared) this far beyond D_detect [m].
DETECT_HYSTERESIS = 1.0


# ----------------------------------------------------------------------------
# Geometry (eqs. 4-10) and cone merging (eqs. 33-42)
# ----------------------------------------------------------------------------


@jit
def wrap(a):
    """Angle ``a`` wrapped to (-pi, pi] in [rad]."""
    r = (a + PI) % TWO_PI  # Python semantics: r in [0, 2 pi)
    if r <= 0.0:
        r = TWO_PI
    return r - PI


@jit
def cone(px, py, psi_m, ox, oy, boundary_radius):
    """Collision-cone geometry of one obstacle seen from the vehicle.

    Args:
        px, py: Vehicle position in [m].
        psi_m: Vehicle heading in [rad].
        ox, oy: Obstacle centre in [m].
        boundary_radius: R = R_mc + R_ob in [m].

    Returns:
        (Dt [m], psi_mo [rad], alpha [rad], beta [rad]): distance (eq. 13),
        bearing to the obstacle, collision-detection angle alpha = psi_m -
        psi_mo (wrapped), and the half-angle beta = asin(R/Dt) of eq. 12, which
        is pi/2 when the vehicle is on or inside the boundary sphere.
    """
    dx = ox - px
    dy = oy - py
    dt = math.hypot(dx, dy)
    if dt > 1e-12:
        psi_mo = math.atan2(dy, dx)
    else:
        psi_mo = psi_m  # on the centre: alpha = 0, turn left (SPEC 3.4)
    alpha = wrap(psi_m - psi_mo)
    if dt > boundary_radius:
        beta = math.asin(boundary_radius / dt)
    else:
        beta = HALF_PI
    return dt, psi_mo, alpha, beta


@jit
def group_cones(rel, half, active, order, group, lower, upper, left_member, right_member):
    """Merge overlapping cones, neighbours by bearing, into groups (eqs. 33-42).

    Args:
        rel: (M,) bearing of each obstacle relative to the heading,
            rel = -alpha, in [rad]; positive is to the left.
        half: (M,) cone half-angle beta of each obstacle in [rad].
        active: (M,) nonzero for the obstacles that take part (detected).
        order, group: (M,) int scratch; ``group[j]`` gets the group index of
            obstacle j, or -1 when it takes no part.
        lower, upper: (M,) out: right and left edge of group g (relative to
            the heading) in [rad].
        left_member, right_member: (M,) int out: the member of group g whose
            left edge is the group's left edge (N_1), and whose right edge is
            its right edge (P_n).

    Returns:
        The number of groups.
    """
    m = 0
    for j in range(rel.shape[0]):
        group[j] = -1
        if active[j] != 0:
            # insertion sort by the right edge, so a wide cone joins its neighbours
            k = m
            key = rel[j] - half[j]
            while k > 0 and rel[order[k - 1]] - half[order[k - 1]] > key:
                order[k] = order[k - 1]
                k -= 1
            order[k] = j
            m += 1
    n_groups = 0
    for k in range(m):
        j = order[k]
        lo = rel[j] - half[j]
        hi = rel[j] + half[j]
        if n_groups > 0 and lo <= upper[n_groups - 1]:
            g = n_groups - 1
            if hi > upper[g]:
                upper[g] = hi
                left_member[g] = j
        else:
            g = n_groups
            n_groups += 1
            lower[g] = lo
            upper[g] = hi
            left_member[g] = j
            right_member[g] = j
        group[j] = g
    return n_groups


@jit
def choose_side(alpha, group, g, left_member, right_member, beta):
    """Turn direction for group g: +1 left, -1 right (SPEC 2, several obstacles).

    All members' alpha >= 0: left; all <= 0: right; mixed: compare the errors
    to the group's left edge (member N_1) and right edge (member P_n).
    """
    all_pos = True
    all_neg = True
    for j in range(alpha.shape[0]):
        if group[j] == g:
            if alpha[j] < 0.0:
                all_pos = False
            if alpha[j] > 0.0:
                all_neg = False
    if all_pos:
        return SIDE_LEFT
    if all_neg:
        return SIDE_RIGHT
    jl = left_member[g]
    jr = right_member[g]
    e_left = beta[jl] - alpha[jl]
    e_right = -beta[jr] - alpha[jr]
    if abs(e_left) > abs(e_right):
        return SIDE_RIGHT
    return SIDE_LEFT


@jit
def segment_blocked(px, py, tx, ty, ox, oy, boundary_radius):
    """True if the segment from (px, py) to (tx, ty) enters the boundary circle."""
    dx = tx - px
    dy = ty - py
    L2 = dx * dx + dy * dy
    if L2 < 1e-18:
        s = 0.0
    else:
        s = ((ox - px) * dx + (oy - py) * dy) / L2
        s = min(1.0, max(0.0, s))
    cx = px + s * dx - ox
    cy = py + s * dy - oy
    return cx * cx + cy * cy < boundary_radius * boundary_radius


@jit
def gain_law(e, dt, beta, k1, k2):
    """The Lyapunov guidance law (eqs. 24-25).

    Returns (v [m/s], omega [rad/s]): v = k1 Dt cos(beta), omega = k1 sin(e) + k2 e,
    which gives V' = -k2 e^2 for V = e^2 / 2 under eq. 22.
    """
    return k1 * dt * math.cos(beta), k1 * math.sin(e) + k2 * e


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


# ----------------------------------------------------------------------------
# Guidance (outer loop, eqs. 11-49 and the closures of SPEC 3)
# ----------------------------------------------------------------------------


@jit
def _event(EV, CI, i, t, kind, obstacle, value, side):
    n = CI[i, CI_NEV]
    if n < EV.shape[1]:
        EV[i, n, EV_T] = t
        EV[i, n, EV_TYPE] = kind
        EV[i, n, EV_OBSTACLE] = obstacle
        EV[i, n, EV_VALUE] = value
        EV[i, n, EV_SIDE] = side
        CI[i, CI_NEV] = n + 1
    else:
        CI[i, CI_EV_LOST] += 1


@jit
def _set_outcome(CF, CI, i, t, outcome):
    if CI[i, CI_OUTCOME] == OUT_NONE:
        CI[i, CI_OUTCOME] = outcome
        CF[i, CF_END_T] = t


@jit
def _observe_obstacle(OBS, OI, OF, P, i, j, px, py, psi_m, d_detect):
    """Geometry of obstacle j as vehicle i sees it, into OF; returns (Dt, alpha, beta, R).

    Beyond the sensor (not detected, farther than D_detect) only Dt is known:
    the angles are NaN there, and the trigonometry is skipped.
    """
    R = P[i, P_RMC] + OBS[i, j, OB_R]
    ox = OBS[i, j, OB_X]
    oy = OBS[i, j, OB_Y]
    dt = math.hypot(ox - px, oy - py)
    if OI[i, j, OI_DETECTED] == 0 and dt > d_detect and dt > R:
        psi_mo = math.nan
        alpha = math.nan
        beta = math.nan
    else:
        dt, psi_mo, alpha, beta = cone(px, py, psi_m, ox, oy, R)
    OF[i, j, OF_DT] = dt
    OF[i, j, OF_ALPHA] = alpha
    OF[i, j, OF_BETA] = beta
    OF[i, j, OF_PSI_MO] = psi_mo
    OF[i, j, OF_R] = R
    return dt, alpha, beta, R


@jit
def observe(X, P, OBS, NOBS, OI, OF):
    """Refresh every vehicle's obstacle geometry (OF) where it stands, without
    advancing time or deciding anything: for showing an edit made while paused."""
    for i in range(X.shape[0]):
        psi_m = wrap(X[i, X_PSI])
        for j in range(NOBS[i]):
            _observe_obstacle(OBS, OI, OF, P, i, j, X[i, X_X], X[i, X_Y], psi_m, P[i, P_DDET])


@jit
def _guidance(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, i, t, scratch_f, scratch_i):
    """One outer-loop update: geometry, mode logic, speed and heading-rate set points."""
    px = X[i, X_X]
    py = X[i, X_Y]
    vx = X[i, X_VX]
    vy = X[i, X_VY]
    speed = math.hypot(vx, vy)
    # The heading psi_m of eq. 3 is the body's yaw, as in the paper's figure 15: it is
    # measured, smooth at any speed, and defined at rest (SPEC 3.4); the velocity set
    # point is laid along it, so the course follows the yaw through the velocity loop.
    psi_m = wrap(X[i, X_PSI])
    CF[i, CF_PSI_M] = psi_m
    ctrl_dt = P[i, P_DT] * P[i, P_CTRL_EVERY]
    k1 = P[i, P_K1]
    k2 = P[i, P_K2]
    d_detect = P[i, P_DDET]
    d_active = P[i, P_DACT]
    v0 = P[i, P_V0]
    margin = P[i, P_MARGIN]
    m = NOBS[i]

    rel = scratch_f[0]
    half = scratch_f[1]
    lower = scratch_f[2]
    upper = scratch_f[3]
    alpha_j = scratch_f[4]
    gmin_dt = scratch_f[5]
    active = scratch_i[0]
    order = scratch_i[1]
    group = scratch_i[2]
    left_member = scratch_i[3]
    right_member = scratch_i[4]

    # --- per-obstacle geometry, detection, collision ---------------------------------
    min_clear = math.inf
    for j in range(m):
        dt, alpha, beta, R = _observe_obstacle(OBS, OI, OF, P, i, j, px, py, psi_m, d_detect)
        clear = dt - R
        if clear < min_clear:
            min_clear = clear
        if OI[i, j, OI_DETECTED] == 0 and dt <= d_detect:
            OI[i, j, OI_DETECTED] = 1
            _event(EV, CI, i, t, EVT_DETECT, j, dt, 0)
        elif OI[i, j, OI_DETECTED] != 0 and dt > d_detect + DETECT_HYSTERESIS:
            OI[i, j, OI_DETECTED] = 0
            OI[i, j, OI_SIDE_MEM] = 0
            OI[i, j, OI_CLEARED] = 0
        if dt < R:
            if OI[i, j, OI_COLLIDING] == 0:
                OI[i, j, OI_COLLIDING] = 1
                _event(EV, CI, i, t, EVT_COLLISION, j, dt, 0)
                _set_outcome(CF, CI, i, t, OUT_COLLIDED)
        else:
            OI[i, j, OI_COLLIDING] = 0
        rel[j] = -alpha
        half[j] = beta
        alpha_j[j] = alpha
        active[j] = OI[i, j, OI_DETECTED]
    for j in range(m, rel.shape[0]):
        active[j] = 0
    CF[i, CF_CLEAR] = min_clear
    if min_clear < CF[i, CF_MIN_CLEAR]:
        CF[i, CF_MIN_CLEAR] = min_clear

    n_groups = group_cones(rel[:m], half[:m], active[:m], order, group, lower, upper,
                           left_member, right_member)
    for g in range(n_groups):
        gmin_dt[g] = math.inf
    for j in range(m):
        g = group[j]
        if g >= 0 and OF[i, j, OF_DT] < gmin_dt[g]:
            gmin_dt[g] = OF[i, j, OF_DT]

    # the group whose merged cone holds the heading and is within D_active
    threat = -1
    for g in range(n_groups):
        if lower[g] < 0.0 < upper[g] and gmin_dt[g] <= d_active:
            threat = g

    mode = CI[i, CI_MODE]
    track = CI[i, CI_TRACK]
    side = CI[i, CI_SIDE]

    # --- avoid: keep the side, follow the group's edge member ------------------------
    if mode == MODE_AVOID:
        if track < 0 or track >= m or group[track] < 0:
            mode = MODE_APPROACH if CI[i, CI_COMPLETED] != 0 else MODE_CRUISE
            track = -1
        else:
            g = group[track]
            track = left_member[g] if side == SIDE_LEFT else right_member[g]
            a = alpha_j[track]
            b = half[track]
            # alpha has left the cone once it passes beta by half the margin, so that
            # the inner loop's jitter at the edge cannot toggle avoid and coast
            b_exit = b + 0.5 * margin
            if (side == SIDE_LEFT and a > b_exit) or (side == SIDE_RIGHT and a < -b_exit):
                _event(EV, CI, i, t, EVT_LEAVE_CONE, track, a, side)
                mode = MODE_COAST

    # --- coast: heading held until the obstacle is behind (definition 5) ------------
    if mode == MODE_COAST:
        if track < 0 or track >= m:
            mode = MODE_APPROACH
            track = -1
        elif math.cos(alpha_j[track]) < 0.0 or active[track] == 0:
            _event(EV, CI, i, t, EVT_COMPLETE, track, alpha_j[track], side)
            g = group[track]
            for j in range(m):
                if (g >= 0 and group[j] == g) or j == track:
                    OI[i, j, OI_CLEARED] = 1
            CI[i, CI_COMPLETED] = 1
            mode = MODE_APPROACH
            track = -1

    # --- activation, armed in every mode but avoid (SPEC 3.2) ------------------------
    if mode != MODE_AVOID and threat >= 0:
        # side hysteresis: a side remembered for any member wins (SPEC 3.3)
        side = 0
        best = math.inf
        for j in range(m):
            if group[j] == threat and OI[i, j, OI_SIDE_MEM] != 0 and OF[i, j, OF_DT] < best:
                side = OI[i, j, OI_SIDE_MEM]
                best = OF[i, j, OF_DT]
        if side == 0:
            side = choose_side(alpha_j[:m], group, threat, left_member, right_member, half)
        for j in range(m):
            if group[j] == threat:
                OI[i, j, OI_SIDE_MEM] = side
                OI[i, j, OI_CLEARED] = 0
        track = left_member[threat] if side == SIDE_LEFT else right_member[threat]
        _event(EV, CI, i, t, EVT_ACTIVATE, track, OF[i, track, OF_DT], side)
        mode = MODE_AVOID

    # --- set points -------------------------------------------------------------------
    vsp_x0 = CF[i, CF_VSPX]
    vsp_y0 = CF[i, CF_VSPY]
    omega = 0.0
    v_cmd = v0
    use_omega = True
    tx = TGT[i, 0]
    ty = TGT[i, 1]
    d_t = math.hypot(tx - px, ty - py)
    if mode == MODE_AVOID:
        a = alpha_j[track]
        b = half[track]
        e = side * (b + margin) - a  # eq. 11 with the completion margin (SPEC 3.1)
        v_cmd, omega = gain_law(e, OF[i, track, OF_DT], b, k1, k2)
    elif mode == MODE_COAST:
        omega = 0.0
        v_cmd = v0
    else:
        # target approach (eqs. 43-49), avoidance armed
        if d_t < P[i, P_ARRR] and speed < P[i, P_ARRV]:
            if mode != MODE_ARRIVED:
                _event(EV, CI, i, t, EVT_ARRIVE, -1, d_t, 0)
                _set_outcome(CF, CI, i, t, OUT_ARRIVED)
                if CF[i, CF_ARRIVE_T] < 0.0:
                    CF[i, CF_ARRIVE_T] = t
            mode = MODE_ARRIVED
        elif mode == MODE_ARRIVED and d_t > 3.0 * P[i, P_ARRR]:
            # the target moved (live session): a new flight, its outcome still to come
            mode = MODE_APPROACH if CI[i, CI_COMPLETED] != 0 else MODE_CRUISE
            if CI[i, CI_OUTCOME] == OUT_ARRIVED:
                CI[i, CI_OUTCOME] = OUT_NONE
                CF[i, CF_ARRIVE_T] = -1.0
        blocked = False
        for j in range(m):
            if active[j] != 0 and segment_blocked(px, py, tx, ty, OBS[i, j, OB_X],
                                                  OBS[i, j, OB_Y], OF[i, j, OF_R]):
                blocked = True
        psi_t = math.atan2(ty - py, tx - px)
        if not blocked or mode == MODE_ARRIVED:
            # area 2: straight line, position P-controller, speed v0 shrinking within stop_radius
            s = min(v0, P[i, P_KPPOS] * d_t)
            if d_t > 1e-9:
                CF[i, CF_VSPX] = s * (tx - px) / d_t
                CF[i, CF_VSPY] = s * (ty - py) / d_t
            else:
                CF[i, CF_VSPX] = 0.0
                CF[i, CF_VSPY] = 0.0
            # the body turns to face T with the heading P-controller of eq. 43
            if d_t > P[i, P_ARRR] + 0.25:
                omega = P[i, P_KPHEAD] * wrap(psi_t - psi_m)
            v_cmd = s
            use_omega = False
        else:
            # area 1: constant speed, heading P-controller (eq. 43), the target bearing
            # pushed out of any armed cone it lies in (the guard of SPEC 3.2)
            rel_t = wrap(psi_t - psi_m)
            for g in range(n_groups):
                if gmin_dt[g] <= d_active and lower[g] < rel_t < upper[g]:
                    gside = 0
                    for j in range(m):
                        if group[j] == g and OI[i, j, OI_SIDE_MEM] != 0:
                            gside = OI[i, j, OI_SIDE_MEM]
                    if gside == 0:
                        gside = SIDE_LEFT if upper[g] - rel_t <= rel_t - lower[g] else SIDE_RIGHT
                    if gside == SIDE_LEFT:
                        rel_t = upper[g] + P[i, P_GUARD]
                    else:
                        rel_t = lower[g] - P[i, P_GUARD]
            omega = P[i, P_KPHEAD] * wrap(rel_t)
            v_cmd = v0

    w_max = P[i, P_WMAXYAW]
    omega = min(w_max, max(-w_max, omega))
    CF[i, CF_PSI_CMD] = wrap(CF[i, CF_PSI_CMD] + omega * ctrl_dt)
    if use_omega:
        v_cmd = min(P[i, P_VMAX], max(0.0, v_cmd))
        # radial-speed barrier: while the heading is inside a detected sphere's cone
        # (flying straight on would hit it), the speed towards it is at most
        # barrier_rate x clearance, so the clearance can only shrink exponentially
        for j in range(m):
            ca = math.cos(alpha_j[j])
            if active[j] != 0 and ca > 1e-9 and abs(alpha_j[j]) < half[j]:
                v_cmd = min(v_cmd, P[i, P_BARRIER] * max(0.0, OF[i, j, OF_DT] - OF[i, j, OF_R]) / ca)
        # speeding up is rate-limited; slowing down is not (the law's v is the safety)
        v_cmd = min(v_cmd, CF[i, CF_SPEED_CMD] + P[i, P_MAXACC] * ctrl_dt)
        CF[i, CF_VSPX] = v_cmd * math.cos(psi_m)
        CF[i, CF_VSPY] = v_cmd * math.sin(psi_m)
    CF[i, CF_OMEGA] = omega
    CF[i, CF_SPEED_CMD] = v_cmd
    # acceleration feedforward: the set point's rate of change, bounded, so the velocity
    # loop follows the guidance's turns and slow-downs without lag
    ax_ff = (CF[i, CF_VSPX] - vsp_x0) / ctrl_dt
    ay_ff = (CF[i, CF_VSPY] - vsp_y0) / ctrl_dt
    a_ff = math.hypot(ax_ff, ay_ff)
    if a_ff > FEEDFORWARD_MAX:
        ax_ff *= FEEDFORWARD_MAX / a_ff
        ay_ff *= FEEDFORWARD_MAX / a_ff
    CF[i, CF_AFFX] = ax_ff
    CF[i, CF_AFFY] = ay_ff

    # --- stuck: no progress towards T for stuck_window (SPEC 3.3) --------------------
    if mode != MODE_ARRIVED:
        if d_t < CF[i, CF_BEST_D] - P[i, P_STUCKP]:
            CF[i, CF_BEST_D] = d_t
            CF[i, CF_BEST_T] = t
        elif t - CF[i, CF_BEST_T] > P[i, P_STUCKW]:
            _event(EV, CI, i, t, EVT_STUCK, -1, d_t, 0)
            _set_outcome(CF, CI, i, t, OUT_STUCK)
            CF[i, CF_BEST_D] = d_t
            CF[i, CF_BEST_T] = t
    else:
        CF[i, CF_BEST_D] = d_t
        CF[i, CF_BEST_T] = t

    # --- what is drawn and logged: the numbers used above ------------------------------
    for j in range(m):
        if active[j] == 0:
            st = OBS_UNSEEN
        elif mode == MODE_AVOID and j == track:
            st = OBS_TRACKED
        elif group[j] >= 0 and lower[group[j]] < 0.0 < upper[group[j]]:
            st = OBS_THREAT
        elif OI[i, j, OI_CLEARED] != 0:
            st = OBS_CLEARED
        else:
            st = OBS_DETECTED
        OI[i, j, OI_STATE] = st
        OI[i, j, OI_GROUP] = group[j]
    # readouts refer to the tracked obstacle, else to the nearest detected one
    tracking = (mode == MODE_AVOID or mode == MODE_COAST) and track >= 0
    focus = track if tracking else -1
    if focus < 0:
        best = math.inf
        for j in range(m):
            if active[j] != 0 and OF[i, j, OF_DT] - OF[i, j, OF_R] < best:
                best = OF[i, j, OF_DT] - OF[i, j, OF_R]
                focus = j
    CI[i, CI_FOCUS] = focus
    if focus >= 0:
        a = alpha_j[focus]
        b = half[focus]
        fside = side if tracking else (SIDE_LEFT if a >= 0.0 else SIDE_RIGHT)
        CF[i, CF_ALPHA] = a
        CF[i, CF_BETA] = fside * b
        CF[i, CF_E] = fside * b - a if tracking else math.nan  # e exists while tracking
        CF[i, CF_FOCUS_DT] = OF[i, focus, OF_DT]
    else:
        CF[i, CF_ALPHA] = math.nan
        CF[i, CF_BETA] = math.nan
        CF[i, CF_E] = math.nan
        CF[i, CF_FOCUS_DT] = math.nan
    CI[i, CI_MODE] = mode
    CI[i, CI_TRACK] = track
    CI[i, CI_SIDE] = side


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
    scratch_f = np.empty((6, m_max))
    scratch_i = np.zeros((5, m_max), dtype=np.int64)
    for i in range(X.shape[0]):
        _advance_one(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, LG, LD, i, n_steps, k, tmp,
                     scratch_f, scratch_i)
