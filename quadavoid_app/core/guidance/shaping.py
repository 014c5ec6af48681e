"""Set-point shaping: heading-rate and speed limits, the acceleration limit, the
radial-speed barrier (on the closing speed relative to a moving obstacle, for the
relative law) and the acceleration feedforward to the velocity loop."""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import norm_above, wrap
from ..layout import (
    CF_AFFX,
    CF_AFFY,
    CF_CLEAR,
    CF_OMEGA,
    CF_PSI_CMD,
    CF_SPEED_CMD,
    CF_VSPX,
    CF_VSPY,
    OB_VX,
    OB_VY,
    OF_DT,
    OF_PSI_MO,
    OF_R,
    P_BARRIER,
    P_CTRL_EVERY,
    P_DT,
    P_KPV,
    P_MAXACC,
    P_REL_CLEAR,
    P_SAFETY,
    P_V0,
    P_VMAX,
    P_WMAXYAW,
    SAFETY_BRAKE,
)
from .perceive import SF_ALPHA, SF_ALPHA_C, SF_HALF, SI_ACTIVE

__all__ = ["FEEDFORWARD_MAX", "YAW_CLEARANCE", "radial_limit", "relative_barrier", "sidestep",
           "dodge", "shape"]

# Largest acceleration feedforward from the guidance to the velocity loop [m/s^2].
FEEDFORWARD_MAX = 3.0
# Below this clearance the yaw rate of a velocity set point shrinks in proportion [m].
YAW_CLEARANCE = 0.5
# A mover whose bearing is more than acos(SIDE_COS) (60 deg) off the course closes from
# behind or from the side (:func:`sidestep`).
SIDE_COS = 0.5
# The miss distance beyond the boundary circle a step aside opens [m] ...
SIDESTEP_MARGIN = 0.5
# ... by the closest approach, taken as at least this far off [s] ...
SIDESTEP_MIN_TIME = 1.0
# ... once it is at most this far off [s] (the time D_active gives at cruise): a slow
# mover far away does not keep the vehicle drifting off T.
SIDESTEP_HORIZON = 3.0
# The dodge (:func:`dodge`) looks this far ahead for a mover meeting the vehicle [s] ...
DODGE_HORIZON = 3.0
# ... in steps of this [s] ...
DODGE_STEP = 0.1
# ... and for a sphere at rest only this far [s]: the laws and the barrier steer round what
# stands still, the dodge only must not run into it.
DODGE_STATIC_HORIZON = 1.5
# The miss distance beyond a mover's boundary circle a dodge keeps [m].
DODGE_MARGIN = 0.3
# The set points a dodge chooses among: headings round the circle, at these multiples of
# cruise (within v_max), and rest.
DODGE_HEADINGS = 24
DODGE_SPEEDS = (0.5, 1.0, 1.5, 2.0)


@jit
def radial_limit(P, OF, i, j, v_r):
    """Largest speed [m/s] of the set point towards obstacle j, the vehicle closing
    on it at v_r [m/s] now: a barrier of relative degree two.

    The clearance c = Dt - R should shrink at most exponentially, v_r <= lam c
    (lam = barrier_rate). The velocity loop follows the set point with a lag,
    dv_r/dt = kp_velocity (v_sp - v_r), so holding the set point under lam c alone
    lets v_r overshoot it (from v_r = lam c the clearance reaches 0 in 0.6 s at the
    default gains). Keeping h = lam c - v_r >= 0 with dh/dt >= -lam h instead gives
    v_sp <= v_r (1 - 2 lam / kp) + lam^2 c / kp: the inner loop's lag accounted for.
    """
    return _barrier(P, i, v_r, max(0.0, OF[i, j, OF_DT] - OF[i, j, OF_R]))


@jit
def _barrier(P, i, v_r, c):
    """v_r (1 - 2 lam / kp) + lam^2 c / kp [m/s] for the closing speed v_r [m/s] and the
    clearance c [m] (see :func:`radial_limit`)."""
    lam = P[i, P_BARRIER]
    k = P[i, P_KPV]
    return v_r * (1.0 - 2.0 * lam / k) + lam * lam * c / k


@jit
def _moving(OBS, i, j, scratch_i):
    """Obstacle j is detected and moves in the plane."""
    return scratch_i[SI_ACTIVE, j] != 0 and (OBS[i, j, OB_VX] != 0.0 or OBS[i, j, OB_VY] != 0.0)


@jit
def _any_moving(OBS, i, m, scratch_i):
    """Some detected obstacle moves in the plane."""
    for j in range(m):
        if _moving(OBS, i, j, scratch_i):
            return True
    return False


@jit
def _relative_bound(P, OBS, OF, i, j, vx, vy):
    """The barrier towards obstacle j as a half-plane of velocity set points,
    n . v_sp <= b: returns (nx, ny, b [m/s]), n the unit bearing to it.

    Towards a moving obstacle it holds the closing speed relative to it; towards one at
    rest, the static barrier (:func:`radial_limit`) on the whole set point, never below
    zero, so that braking to rest always keeps every obstacle at rest."""
    ovx = OBS[i, j, OB_VX]
    ovy = OBS[i, j, OB_VY]
    nx = math.cos(OF[i, j, OF_PSI_MO])
    ny = math.sin(OF[i, j, OF_PSI_MO])
    if ovx == 0.0 and ovy == 0.0:
        return nx, ny, max(0.0, radial_limit(P, OF, i, j, vx * nx + vy * ny))
    # the clearance above relative_clearance, negative within it: the set point then
    # moves away from the obstacle faster than it closes
    c = OF[i, j, OF_DT] - OF[i, j, OF_R] - P[i, P_REL_CLEAR]
    w_r = (vx - ovx) * nx + (vy - ovy) * ny  # closing speed relative to it
    return nx, ny, nx * ovx + ny * ovy + _barrier(P, i, w_r, c)


@jit
def _bounding(P, OBS, OF, i, j, vx, vy, movers, scratch_i):
    """Obstacle j takes part in the relative barrier: detected and moving (if ``movers``),
    or detected, at rest and near enough that its half-plane can cut a set point within
    v_max."""
    if scratch_i[SI_ACTIVE, j] == 0:
        return False
    if OBS[i, j, OB_VX] != 0.0 or OBS[i, j, OB_VY] != 0.0:
        return movers
    _, _, b = _relative_bound(P, OBS, OF, i, j, vx, vy)
    return b < P[i, P_VMAX]


@jit
def _violation(P, OBS, OF, i, m, vx, vy, ux, uy, with_speed, movers, scratch_i):
    """How far the set point (ux, uy) [m/s] breaks the worst of the relative barriers (and,
    ``with_speed``, the speed limit v_max) [m/s]; 0 when it keeps them all."""
    worst = max(0.0, math.sqrt(ux * ux + uy * uy) - P[i, P_VMAX]) if with_speed else 0.0
    for j in range(m):
        if _bounding(P, OBS, OF, i, j, vx, vy, movers, scratch_i):
            nx, ny, b = _relative_bound(P, OBS, OF, i, j, vx, vy)
            worst = max(worst, nx * ux + ny * uy - b)
    return worst


@jit
def relative_barrier(P, OBS, OF, i, m, vx, vy, vx_sp, vy_sp, scratch_i):
    """The barrier of :func:`radial_limit` on the closing speed relative to each detected
    moving obstacle (Chakravarthy and Ghose 1998), for the vehicle at (vx, vy) [m/s]:
    the velocity set point nearest (vx_sp, vy_sp) [m/s] that keeps every one of them
    (half-planes of velocities; the nearest point of their intersection lies on one
    line or where two meet), or, where they cannot all hold (closing from two sides at
    once), the one that breaks them least. Unlike the static barrier, which only
    brakes, it can push the set point away from an obstacle that closes faster than
    the vehicle flies away from it.

    While a moving obstacle is in sight, the detected obstacles at rest take part too,
    each with the static barrier as a half-plane (:func:`_relative_bound`): the set
    point the law builds in a mover's frame (the mover's velocity plus its own) and
    every push away from a mover are then held, like the law's own speed, under what
    the static barrier allows towards each sphere at rest, so that evading a mover
    never drives the vehicle into a sphere at rest. With no moving obstacle in sight
    the set point is left as it is."""
    if not _any_moving(OBS, i, m, scratch_i):
        return vx_sp, vy_sp
    return _project(P, OBS, OF, i, m, vx, vy, vx_sp, vy_sp, True, scratch_i)


@jit
def _project(P, OBS, OF, i, m, vx, vy, vx_sp, vy_sp, movers, scratch_i):
    """The set point nearest (vx_sp, vy_sp) [m/s] within the half-planes of
    :func:`_relative_bound` (of the moving obstacles too if ``movers``), or the one that
    breaks them least; see :func:`relative_barrier`."""
    if _violation(P, OBS, OF, i, m, vx, vy, vx_sp, vy_sp, False, movers, scratch_i) <= 0.0:
        return vx_sp, vy_sp
    best_v = math.inf
    best_d = math.inf
    best_x = vx_sp
    best_y = vy_sp
    for j in range(m):
        if not _bounding(P, OBS, OF, i, j, vx, vy, movers, scratch_i):
            continue
        nx, ny, b = _relative_bound(P, OBS, OF, i, j, vx, vy)
        for k in range(j, m):
            if k == j:
                # on line j: the projection of the set point
                d = nx * vx_sp + ny * vy_sp - b
                ux = vx_sp - d * nx
                uy = vy_sp - d * ny
            elif _bounding(P, OBS, OF, i, k, vx, vy, movers, scratch_i):
                # where lines j and k meet
                mx, my, c = _relative_bound(P, OBS, OF, i, k, vx, vy)
                det = nx * my - ny * mx
                if abs(det) < 1e-6:
                    continue
                ux = (b * my - c * ny) / det
                uy = (nx * c - mx * b) / det
            else:
                continue
            v = _violation(P, OBS, OF, i, m, vx, vy, ux, uy, True, movers, scratch_i)
            d2 = (ux - vx_sp) ** 2 + (uy - vy_sp) ** 2
            if v < best_v - 1e-12 or (v <= best_v + 1e-12 and d2 < best_d):
                best_v = v
                best_d = d2
                best_x = ux
                best_y = uy
    s = math.sqrt(best_x * best_x + best_y * best_y)
    if s > P[i, P_VMAX]:
        best_x *= P[i, P_VMAX] / s
        best_y *= P[i, P_VMAX] / s
    return best_x, best_y


@jit
def sidestep(P, OBS, OF, i, m, psi_m, vx, vy, ux, uy, scratch_i):
    """The velocity set point (ux, uy) [m/s] with a step aside from every detected mover
    that closes from behind or from the side (its bearing more than SIDE_ANGLE off the
    course, or the heading at rest) on a course that would pass within its boundary
    circle plus SIDESTEP_MARGIN: the set point's component across the mover's relative
    motion, away from it, is raised to what opens that miss distance by the closest
    approach (twice over, for the velocity loop's lag), at most v_max, once that closest
    approach is at most SIDESTEP_HORIZON away. The cone laws look
    ahead; this makes an obstacle overtaking the vehicle, or coming at it from the side,
    one it gets out of the way of, sideways rather than by outrunning it.
    Returns (ux, uy, whether it stepped aside)."""
    stepped = False
    course = math.atan2(vy, vx) if norm_above(vx, vy, 0.3) else psi_m
    for j in range(m):
        if not _moving(OBS, i, j, scratch_i):
            continue
        psi_mo = OF[i, j, OF_PSI_MO]
        if math.cos(wrap(psi_mo - course)) > SIDE_COS:
            continue  # ahead: the law's cones see it
        # the mover's position and velocity relative to the vehicle
        rx = OF[i, j, OF_DT] * math.cos(psi_mo)
        ry = OF[i, j, OF_DT] * math.sin(psi_mo)
        wx = OBS[i, j, OB_VX] - vx
        wy = OBS[i, j, OB_VY] - vy
        w2 = wx * wx + wy * wy
        closing = -(rx * wx + ry * wy)
        if w2 < 1e-9 or closing <= 0.0:
            continue
        t_c = closing / w2  # time of the closest approach [s]
        if t_c > SIDESTEP_HORIZON:
            continue
        # from the mover to the vehicle at the closest approach
        qx = -(rx + wx * t_c)
        qy = -(ry + wy * t_c)
        miss = math.sqrt(qx * qx + qy * qy)
        need = OF[i, j, OF_R] + SIDESTEP_MARGIN
        if miss >= need:
            continue
        if miss < 1e-6:  # dead on: step to the left of its relative motion
            qx = -wy
            qy = wx
            miss = 0.0
        qn = math.sqrt(qx * qx + qy * qy)
        nx = qx / qn
        ny = qy / qn
        lateral = min(P[i, P_VMAX], 2.0 * (need - miss) / max(t_c, SIDESTEP_MIN_TIME))
        # the relative lateral speed needed, as the vehicle's: the mover's own across it
        lateral += OBS[i, j, OB_VX] * nx + OBS[i, j, OB_VY] * ny
        now = ux * nx + uy * ny
        if now < lateral:
            ux += (lateral - now) * nx
            uy += (lateral - now) * ny
            stepped = True
    if stepped:
        s = math.sqrt(ux * ux + uy * uy)
        if s > P[i, P_VMAX]:
            ux *= P[i, P_VMAX] / s
            uy *= P[i, P_VMAX] / s
    return ux, uy, stepped


@jit
def _dodge_clearance(P, OBS, OF, i, m, vx, vy, ux, uy, movers, statics, scratch_i):
    """Least clearance [m] over the next DODGE_HORIZON of the vehicle flying towards the set
    point (ux, uy) [m/s] from (vx, vy) [m/s] (the velocity loop's first-order response,
    kp_velocity), from the boundary circles of the detected movers moving on at their
    velocity (if ``movers``) and of the detected spheres at rest over
    DODGE_STATIC_HORIZON (if ``statics``), less DODGE_MARGIN for a mover: (least over
    movers, least over spheres at rest)."""
    k = P[i, P_KPV]
    n = int(round(DODGE_HORIZON / DODGE_STEP))
    n_s = int(round(DODGE_STATIC_HORIZON / DODGE_STEP))
    least_m = math.inf
    least_s = math.inf
    for j in range(m):
        if scratch_i[SI_ACTIVE, j] == 0:
            continue
        wx = OBS[i, j, OB_VX]
        wy = OBS[i, j, OB_VY]
        mover = wx != 0.0 or wy != 0.0
        if (mover and not movers) or (not mover and not statics):
            continue
        ox = OF[i, j, OF_DT] * math.cos(OF[i, j, OF_PSI_MO])
        oy = OF[i, j, OF_DT] * math.sin(OF[i, j, OF_PSI_MO])
        R = OF[i, j, OF_R] + (DODGE_MARGIN if mover else 0.0)
        for s in range(1, (n if mover else n_s) + 1):
            t = s * DODGE_STEP
            lag = (1.0 - math.exp(-k * t)) / k
            dx = ux * t + (vx - ux) * lag - ox - wx * t
            dy = uy * t + (vy - uy) * lag - oy - wy * t
            c = math.sqrt(dx * dx + dy * dy) - R
            if mover:
                least_m = min(least_m, c)
            else:
                least_s = min(least_s, c)
    return least_m, least_s


@jit
def dodge(P, OBS, OF, i, m, vx, vy, ux, uy, scratch_i):
    """The velocity set point (ux, uy) [m/s], or, where flying it would bring a detected
    mover within DODGE_MARGIN of the vehicle's boundary circle within DODGE_HORIZON, the
    set point nearest it that keeps every mover that far off over the horizon and runs
    into no detected sphere at rest over DODGE_STATIC_HORIZON (the vehicle at (vx, vy)
    [m/s] following the set point with the velocity loop's lag; the movers on at their
    velocity). Where none does, the one that keeps the most clearance. The cone laws
    answer one tracked obstacle at a time, the step aside one mover from behind: squeezed
    between a mover and a sphere at rest, or between two movers, each answer can run the
    vehicle into the other. Returns (ux, uy, whether it dodged)."""
    least_m, _ = _dodge_clearance(P, OBS, OF, i, m, vx, vy, ux, uy, True, False, scratch_i)
    if least_m >= 0.0:
        return ux, uy, False
    # a candidate may come no nearer a sphere at rest than half the least clearance there
    # is now (where the vehicle is in contact already, so that it can still leave)
    now = math.inf
    for j in range(m):
        if scratch_i[SI_ACTIVE, j] != 0:
            now = min(now, OF[i, j, OF_DT] - OF[i, j, OF_R])
    floor_s = min(0.0, 0.5 * now)
    v0 = P[i, P_V0]
    best_x = ux
    best_y = uy
    best_d = math.inf
    worst_x = 0.0
    worst_y = 0.0
    worst_c = -math.inf
    n_c = DODGE_HEADINGS * len(DODGE_SPEEDS) + 1
    for c in range(n_c):
        if c == n_c - 1:
            cx = 0.0
            cy = 0.0
        else:
            h = 2.0 * math.pi * (c % DODGE_HEADINGS) / DODGE_HEADINGS
            sp = min(P[i, P_VMAX], v0 * DODGE_SPEEDS[c // DODGE_HEADINGS])
            cx = sp * math.cos(h)
            cy = sp * math.sin(h)
        c_m, c_s = _dodge_clearance(P, OBS, OF, i, m, vx, vy, cx, cy, True, True, scratch_i)
        if c_m >= 0.0 and c_s >= floor_s:
            d2 = (cx - ux) ** 2 + (cy - uy) ** 2
            if d2 < best_d:
                best_d = d2
                best_x = cx
                best_y = cy
        elif best_d == math.inf:
            worst = min(c_m, c_s - floor_s)
            if worst > worst_c:
                worst_c = worst
                worst_x = cx
                worst_y = cy
    if best_d == math.inf:
        return worst_x, worst_y, True
    return best_x, best_y, True


@jit
def shape(CF, P, OBS, OF, i, m, psi_m, moving, track, edge_tracking, relative, vx, vy, v_cmd,
          omega, along_heading, vx_sp, vy_sp, scratch_f, scratch_i):
    """Limit a law's set point (see :mod:`.laws`) and hand it to the inner loop
    (CF_PSI_CMD, CF_OMEGA, CF_VSPX/Y, CF_SPEED_CMD, CF_AFFX/Y).

    The same limits hold for every mode and every law: the heading rate within
    omega_max, the speed within v_max and rising at most max_accel, and the
    radial-speed barrier of :func:`radial_limit` (the vehicle's velocity (vx,
    vy) [m/s] towards a detected sphere held under barrier_rate x clearance, so
    the clearance can only shrink exponentially). It holds towards every
    detected sphere the set point closes on (the heading's or the course's
    alpha within 90 deg), except that while ``edge_tracking`` (the paper's avoid
    and coast, which fly just outside the edge of ``track``'s cone at the speed
    of eq. 24) it holds towards ``track`` only when the heading or the course
    (while moving) runs into its cone.

    With ``relative`` (the relative law, which knows how each obstacle moves), the
    barrier towards a moving obstacle holds the closing speed relative to it
    instead, on the whole set point: :func:`relative_barrier`. Towards an
    obstacle at rest nothing changes.
    """
    ctrl_dt = P[i, P_DT] * P[i, P_CTRL_EVERY]
    # a bound on every radial_limit below: where it is above the speed, no trigonometry
    speed = math.sqrt(vx * vx + vy * vy)
    lam = P[i, P_BARRIER]
    k_v = P[i, P_KPV]
    slack = -abs(1.0 - 2.0 * lam / k_v) * speed
    vsp_x0 = CF[i, CF_VSPX]
    vsp_y0 = CF[i, CF_VSPY]
    w_max = P[i, P_WMAXYAW]
    if not along_heading:
        # a velocity set point moves the vehicle whatever the body's yaw; turning the
        # body fast tilts the thrust sideways through the attitude loop's lag, which
        # next to a sphere is enough to touch it: the yaw rate shrinks with clearance
        w_max *= min(1.0, max(0.0, CF[i, CF_CLEAR]) / YAW_CLEARANCE)
    omega = min(w_max, max(-w_max, omega))
    CF[i, CF_PSI_CMD] = wrap(CF[i, CF_PSI_CMD] + omega * ctrl_dt)
    # speeding up is rate-limited; slowing down is not (the law's v is the safety)
    v_rise = CF[i, CF_SPEED_CMD] + P[i, P_MAXACC] * ctrl_dt
    if along_heading:
        v_cmd = min(P[i, P_VMAX], max(0.0, v_cmd), v_rise)
        for j in range(m):
            c = max(0.0, OF[i, j, OF_DT] - OF[i, j, OF_R])
            if scratch_i[SI_ACTIVE, j] == 0 or slack + lam * lam * c / k_v >= v_cmd:
                continue
            if relative and (OBS[i, j, OB_VX] != 0.0 or OBS[i, j, OB_VY] != 0.0):
                continue
            if edge_tracking and j == track:
                # towards a sphere the heading or the course would run into
                ca = 0.0
                if abs(scratch_f[SF_ALPHA, j]) < scratch_f[SF_HALF, j]:
                    ca = math.cos(scratch_f[SF_ALPHA, j])
                if moving and abs(scratch_f[SF_ALPHA_C, j]) < scratch_f[SF_HALF, j]:
                    ca = max(ca, math.cos(scratch_f[SF_ALPHA_C, j]))
            else:
                # towards any sphere the heading or the course closes on
                ca = math.cos(scratch_f[SF_ALPHA, j])
                if moving:
                    ca = max(ca, math.cos(scratch_f[SF_ALPHA_C, j]))
            if ca > 1e-9:
                psi_mo = OF[i, j, OF_PSI_MO]
                limit = radial_limit(P, OF, i, j, vx * math.cos(psi_mo) + vy * math.sin(psi_mo))
                if v_cmd * ca > limit:
                    v_cmd = max(0.0, limit) / ca
        # (vx_sp, vy_sp) is the velocity of the frame the law flies in: zero (the
        # world) or, for the relative law, the tracked obstacle's
        vx_sp += v_cmd * math.cos(psi_m)
        vy_sp += v_cmd * math.sin(psi_m)
    else:
        # (norms as square roots: libm's hypot guards against overflow, at several
        # times the cost, and these speeds are a few m/s)
        s = math.sqrt(vx_sp * vx_sp + vy_sp * vy_sp)
        if s > P[i, P_VMAX]:
            vx_sp *= P[i, P_VMAX] / s
            vy_sp *= P[i, P_VMAX] / s
            s = P[i, P_VMAX]
        # the set point moves by at most max_accel: it may shrink along itself at once
        # (stopping on T), but turning or speeding up is rate-limited, so a course
        # reversal next to a sphere is flown as a gentle deceleration, not a jump
        s0 = math.sqrt(vsp_x0 * vsp_x0 + vsp_y0 * vsp_y0)
        k = min(1.0, s / s0) if s0 > 1e-9 else 0.0
        dx = vx_sp - k * vsp_x0
        dy = vy_sp - k * vsp_y0
        dv = math.sqrt(dx * dx + dy * dy)
        dv_max = P[i, P_MAXACC] * ctrl_dt
        if dv > dv_max:
            dx *= dv_max / dv
            dy *= dv_max / dv
        vx_sp = k * vsp_x0 + dx
        vy_sp = k * vsp_y0 + dy
        s = math.sqrt(vx_sp * vx_sp + vy_sp * vy_sp)  # the loop below only shrinks it
        for j in range(m):
            # the set point keeps its motion along the sphere, loses what goes towards it
            c = max(0.0, OF[i, j, OF_DT] - OF[i, j, OF_R])
            if scratch_i[SI_ACTIVE, j] == 0 or slack + lam * lam * c / k_v >= s:
                continue
            if relative and (OBS[i, j, OB_VX] != 0.0 or OBS[i, j, OB_VY] != 0.0):
                continue
            nx = math.cos(OF[i, j, OF_PSI_MO])
            ny = math.sin(OF[i, j, OF_PSI_MO])
            limit = radial_limit(P, OF, i, j, vx * nx + vy * ny)
            radial = vx_sp * nx + vy_sp * ny
            if radial > limit:
                vx_sp -= (radial - limit) * nx
                vy_sp -= (radial - limit) * ny
        v_cmd = math.sqrt(vx_sp * vx_sp + vy_sp * vy_sp)
    if _any_moving(OBS, i, m, scratch_i):
        vx_sp, vy_sp, stepped = sidestep(P, OBS, OF, i, m, psi_m, vx, vy, vx_sp, vy_sp,
                                         scratch_i)
        if relative:
            vx_sp, vy_sp = _project(P, OBS, OF, i, m, vx, vy, vx_sp, vy_sp, True, scratch_i)
        elif stepped:
            # the step aside keeps the static barrier towards every sphere at rest
            vx_sp, vy_sp = _project(P, OBS, OF, i, m, vx, vy, vx_sp, vy_sp, False, scratch_i)
        if P[i, P_SAFETY] == SAFETY_BRAKE:  # beyond the laws: off with the safety layer
            vx_sp, vy_sp, _ = dodge(P, OBS, OF, i, m, vx, vy, vx_sp, vy_sp, scratch_i)
    CF[i, CF_VSPX] = vx_sp
    CF[i, CF_VSPY] = vy_sp
    CF[i, CF_OMEGA] = omega
    CF[i, CF_SPEED_CMD] = v_cmd
    # acceleration feedforward: the set point's rate of change, bounded, so the velocity
    # loop follows the guidance's turns and slow-downs without lag
    ax_ff = (vx_sp - vsp_x0) / ctrl_dt
    ay_ff = (vy_sp - vsp_y0) / ctrl_dt
    if norm_above(ax_ff, ay_ff, FEEDFORWARD_MAX):
        a_ff = math.hypot(ax_ff, ay_ff)
        ax_ff *= FEEDFORWARD_MAX / a_ff
        ay_ff *= FEEDFORWARD_MAX / a_ff
    CF[i, CF_AFFX] = ax_ff
    CF[i, CF_AFFY] = ay_ff
