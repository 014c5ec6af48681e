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

from ._compile import jit, jit_inline
from .inner_loop import physics_step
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
    CF_MIN_CLEAR,
    CF_OMEGA,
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
    N_CF,
    N_P,
    N_X,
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
    P_ARRR,
    P_ARRV,
    P_BARRIER,
    P_CTRL_EVERY,
    P_DACT,
    P_DDET,
    P_DT,
    P_GUARD,
    P_HALT,
    P_K1,
    P_K2,
    P_KPHEAD,
    P_KPPOS,
    P_LOG_EVERY,
    P_MARGIN,
    P_MAXACC,
    P_NSTEPS,
    P_RMC,
    P_STUCKP,
    P_STUCKW,
    P_V0,
    P_VMAX,
    P_WMAXYAW,
    SIDE_LEFT,
    SIDE_RIGHT,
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


@jit_inline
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


@jit_inline
def updates_due(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, LG, LD, i, step, ctrl_phase,
                log_phase, scratch_f, scratch_i):
    """The guidance update and the sample due at ``step`` of vehicle i, before its physics.

    ``ctrl_phase`` and ``log_phase`` are ``step`` modulo the guidance and the
    logging period; the caller calls this when either is 0 (a call passes a
    dozen arrays, and numba counts a reference to each: not at every step).
    Returns False when the vehicle stops here (an outcome it halts at).
    """
    t = step * P[i, P_DT]
    if ctrl_phase == 0:
        _guidance(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, i, t, scratch_f, scratch_i)
    halted = P[i, P_HALT] != 0.0 and CI[i, CI_OUTCOME] != OUT_NONE
    if log_phase == 0 or halted:
        _log(X, CF, CI, LG, LD, OF, NOBS, i, t)
    return not halted


@jit_inline
def time_out(X, CF, CI, P, LG, LD, OF, NOBS, i, step):
    """Vehicle i has flown its duration at ``step`` without an outcome: timeout."""
    t = step * P[i, P_DT]
    _set_outcome(CF, CI, i, t, OUT_TIMEOUT)
    if P[i, P_HALT] != 0.0:
        _log(X, CF, CI, LG, LD, OF, NOBS, i, t)


@jit_inline
def next_phase(phase, period):
    """``(step + 1) % period`` from ``phase = step % period``, without a division."""
    phase += 1
    return 0 if phase == period else phase


@jit
def _advance_one(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, LG, LD, i, n_steps, scratch_f,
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
            if not updates_due(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, LG, LD, i, step,
                               ctrl_phase, log_phase, scratch_f, scratch_i):
                break
        physics_step(Xf, i * N_X, CFf, i * N_CF, Pf, i * N_P, 1, TGT[i, 2])
        step += 1
        CI[i, CI_STEP] = step
        ctrl_phase = next_phase(ctrl_phase, ctrl_every)
        log_phase = next_phase(log_phase, log_every)
        if step >= n_total and CI[i, CI_OUTCOME] == OUT_NONE:
            time_out(X, CF, CI, P, LG, LD, OF, NOBS, i, step)


@jit
def guidance_scratch(OBS):
    """Scratch arrays of the guidance, sized for the fleet's obstacle slots."""
    m_max = max(1, OBS.shape[1])
    return np.empty((6, m_max)), np.zeros((5, m_max), dtype=np.int64)


@jit
def advance(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, LG, LD, n_steps):
    """Advance every vehicle by up to ``n_steps`` physics steps, one vehicle after another.

    A vehicle whose parameter ``P_HALT`` is set stops at its first outcome
    (headless runs and batches); otherwise it flies on (the live session).
    Events go to ``EV`` and samples to ``LG``/``LD`` from their counters in
    ``CI``; the caller drains them.
    """
    scratch_f, scratch_i = guidance_scratch(OBS)
    Xf = X.reshape(X.size)
    CFf = CF.reshape(CF.size)
    Pf = P.reshape(P.size)
    for i in range(X.shape[0]):
        _advance_one(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, LG, LD, i, n_steps, scratch_f,
                     scratch_i, Xf, CFf, Pf)
