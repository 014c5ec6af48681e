"""Guidance laws: the set point of one update, given the mode the machine chose.

Every law has the signature of :func:`thanh2018`::

    law(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups, d_t,
        scratch_f, scratch_i) -> (v_cmd, omega, along_heading, vx_sp, vy_sp)

with ``v_cmd`` the speed set point [m/s] and ``omega`` the heading-rate set
point [rad/s]. When ``along_heading`` is true the velocity set point is
(vx_sp, vy_sp) [m/s], the velocity of the frame the law flies in (zero: the
world; an obstacle's velocity for the relative law), plus ``v_cmd`` (after
shaping) along the heading; otherwise (vx_sp, vy_sp) is the velocity set
point itself. :func:`law` picks the law by its number (``LAW_*``, the order
of :data:`..params.LAWS`); the limits and the barrier of :mod:`.shaping`
apply to whatever a law returns.

The laws beside the paper's (sources in :mod:`..params`):

- :func:`thanh2018_relative`: the paper's law in the frame of the tracked
  obstacle, with every cone built on the relative velocity (perception does
  that, :mod:`.perceive`); the same numbers as :func:`thanh2018` when every
  obstacle is at rest.
- :func:`apf`: a potential field, attraction to T and FIRAS repulsion within
  D_detect, its direction flown with the heading rate of eq. 25's form.
- :func:`vo`: velocity obstacles: of the velocities up to v0, the one outside
  every detected obstacle's velocity obstacle (horizon tau) closest to the
  preferred velocity towards T, flown as APF's direction is.
- :func:`orca`: optimal reciprocal collision avoidance (van den Berg, Guy, Lin and
  Manocha 2011): a half-plane of permitted velocities per detected obstacle, the
  velocity closest to the preferred one within all of them and v0 by a
  two-dimensional linear program, as the velocity set point.

APF, VO and ORCA have no cones to follow: they run without the mode machine's avoid
and coast, so they report detect, collision, arrive and stuck, and nothing else.
"""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import in_arc, segment_blocked, turn, wrap
from ..layout import (
    MODE_ARRIVED,
    MODE_AVOID,
    MODE_COAST,
    MOTION_VEHICLE,
    OB_MOTION,
    OB_SHARE,
    OB_VX,
    OB_VY,
    OB_X,
    OB_Y,
    OF_DT,
    OF_R,
    OI_SIDE_MEM,
    P_APF_REP,
    P_ARRR,
    P_CTRL_EVERY,
    P_DACT,
    P_DDET,
    P_DT,
    P_GUARD,
    P_K1,
    P_K2,
    P_KPHEAD,
    P_KPPOS,
    P_MARGIN,
    P_REL_VMIN,
    P_V0,
    P_VO_MARGIN,
    P_VO_TAU,
    SIDE_LEFT,
    SIDE_RIGHT,
    X_VX,
    X_VY,
)
from .perceive import N_SF, SF_ALPHA, SF_GMIN_DT, SF_HALF, SF_LOWER, SF_UPPER, SI_ACTIVE, SI_GROUP

__all__ = [
    "LAW_THANH2018", "LAW_RELATIVE", "LAW_APF", "LAW_VO", "LAW_ORCA", "CONE_LAWS",
    "line_blocked", "gain_law", "thanh2018", "thanh2018_relative", "apf_repulsion", "apf",
    "vo_time_to_collision", "vo", "orca_line", "orca", "law",
]

LAW_THANH2018 = 0
"""The paper's law: eqs. 11-25 in avoidance, 43-49 on the approach."""
LAW_RELATIVE = 1
"""The paper's law on relative velocities (Chakravarthy and Ghose 1998)."""
LAW_APF = 2
"""Artificial potential field (Khatib 1986)."""
LAW_VO = 3
"""Velocity obstacles (Fiorini and Shiller 1998)."""
LAW_ORCA = 4
"""Optimal reciprocal collision avoidance (van den Berg, Guy, Lin and Manocha 2011)."""
CONE_LAWS = (LAW_THANH2018, LAW_RELATIVE)
"""The laws that follow cones through the mode machine's avoid and coast."""

# Rest of the ball the APF repulsion is taken at when the clearance is below it [m]
# (inside the boundary circle the FIRAS term is unbounded).
APF_MIN_CLEARANCE = 0.05
# The VO law's sampling of the velocities reachable in one guidance period.
VO_HEADINGS = 24
VO_SPEEDS = 4


@jit
def vehicle_share(OBS, i, j):
    """The share of the avoidance of row j that vehicle i takes: for another vehicle
    of its scene, OB_SHARE (a half with reciprocity, core/swarm.py); for an obstacle, all."""
    if OBS[i, j, OB_MOTION] == MOTION_VEHICLE:
        return OBS[i, j, OB_SHARE]
    return 1.0


@jit
def target_velocity(v0, kp_pos, px, py, tx, ty, d_t):
    """The straight-line set point towards T (eqs. 43-49, area 2): speed v0 [m/s],
    shrinking as kp_pos * d_t within the stop radius, along the line from (px, py)
    to T (tx, ty) at distance d_t [m]. Returns (speed, vx, vy) [m/s]; zero on T."""
    s = min(v0, kp_pos * d_t)
    if d_t > 1e-9:
        return s, s * (tx - px) / d_t, s * (ty - py) / d_t
    return s, 0.0, 0.0


@jit
def line_blocked(TGT, OBS, OF, i, m, px, py, scratch_i):
    """True if the straight line from (px, py) [m] to T enters a detected obstacle's
    boundary circle (eqs. 44-45). A circle the line leaves from (T's direction away
    from its centre: along the line the distance to the centre only grows) does not
    block it, on its boundary or a rounding inside it, as the barrier can leave a
    vehicle."""
    tx = TGT[i, 0]
    ty = TGT[i, 1]
    for j in range(m):
        if scratch_i[SI_ACTIVE, j] == 0:
            continue
        ox = OBS[i, j, OB_X]
        oy = OBS[i, j, OB_Y]
        if (ox - px) * (tx - px) + (oy - py) * (ty - py) <= 0.0:
            continue
        if segment_blocked(px, py, tx, ty, ox, oy, OF[i, j, OF_R]):
            return True
    return False


@jit
def gain_law(e, dt, beta, k1, k2):
    """The Lyapunov guidance law (eqs. 24-25).

    Returns (v [m/s], omega [rad/s]): v = k1 Dt cos(beta), omega = k1 sin(e) + k2 e,
    which gives V' = -k2 e^2 for V = e^2 / 2 under eq. 22.
    """
    return k1 * dt * math.cos(beta), k1 * math.sin(e) + k2 * e


@jit
def thanh2018(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups, d_t,
              scratch_f, scratch_i):
    """The paper's law (Thanh, Phi, Hong 2018) with the closures of docs/method.md's departures 1-4.

    Avoid: eqs. 11 and 24-25 on the tracked member. Coast: straight on at v0.
    Approach (eqs. 43-49): where no detected obstacle blocks the segment to T, a
    velocity set point straight at T (area 2); else the heading P-controller at
    v0 (area 1) with the target bearing pushed out of any armed cone it lies in.
    """
    v0 = P[i, P_V0]
    if mode == MODE_AVOID:
        a = scratch_f[SF_ALPHA, track]
        b = scratch_f[SF_HALF, track]
        e = side * (b + P[i, P_MARGIN]) - a  # eq. 11 with the completion margin (docs/method.md, departure 1)
        v_cmd, omega = gain_law(e, OF[i, track, OF_DT], b, P[i, P_K1], P[i, P_K2])
        return v_cmd, omega, True, 0.0, 0.0
    if mode == MODE_COAST:
        return v0, 0.0, True, 0.0, 0.0

    # target approach (eqs. 43-49), avoidance armed
    tx = TGT[i, 0]
    ty = TGT[i, 1]
    blocked = line_blocked(TGT, OBS, OF, i, m, px, py, scratch_i)
    psi_t = math.atan2(ty - py, tx - px)
    if not blocked or mode == MODE_ARRIVED:
        # area 2: straight line, position P-controller, speed v0 shrinking within stop_radius
        s, vx, vy = target_velocity(v0, P[i, P_KPPOS], px, py, tx, ty, d_t)
        # the body turns to face T with the heading P-controller of eq. 43
        omega = 0.0
        if d_t > P[i, P_ARRR] + 0.25:
            omega = P[i, P_KPHEAD] * wrap(psi_t - psi_m)
        return s, omega, False, vx, vy
    # area 1: constant speed, heading P-controller (eq. 43), the target bearing
    # pushed out of any armed cone it lies in (the guard of docs/method.md's departure 2)
    rel_t = wrap(psi_t - psi_m)
    for g in range(n_groups):
        lo = scratch_f[SF_LOWER, g]
        hi = scratch_f[SF_UPPER, g]
        if scratch_f[SF_GMIN_DT, g] <= P[i, P_DACT] and in_arc(rel_t, lo, hi):
            # the side remembered by the group's nearest member; else the nearer edge,
            # remembered from now on, so a group that splits for an update keeps it
            gside = 0
            best = math.inf
            for j in range(m):
                if (scratch_i[SI_GROUP, j] == g and OI[i, j, OI_SIDE_MEM] != 0
                        and OF[i, j, OF_DT] < best):
                    gside = OI[i, j, OI_SIDE_MEM]
                    best = OF[i, j, OF_DT]
            d_lo = turn(rel_t - lo)
            if gside == 0:
                gside = SIDE_LEFT if hi - lo - d_lo <= d_lo else SIDE_RIGHT
                for j in range(m):
                    if scratch_i[SI_GROUP, j] == g:
                        OI[i, j, OI_SIDE_MEM] = gside
            if gside == SIDE_LEFT:
                rel_t = hi + P[i, P_GUARD]
            else:
                rel_t = lo - P[i, P_GUARD]
    return v0, P[i, P_KPHEAD] * wrap(rel_t), True, 0.0, 0.0


@jit
def thanh2018_relative(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups,
                       d_t, scratch_f, scratch_i):
    """The paper's law flown in the frame of the tracked obstacle (Chakravarthy and Ghose 1998).

    Perception has built every cone on the velocity relative to its obstacle
    (alpha is the relative course's angle to the bearing); here the relative
    velocity is laid along the heading at the speed of eq. 24, so the set point
    is the obstacle's velocity plus that: eqs. 11-25 hold in the obstacle's frame.
    Coasting past a moving obstacle, a relative course back inside its cone is
    steered onto the edge again (the static law's coast holds the heading), and
    avoiding one, the speed relative to it is at least relative_min_speed: eq. 24's
    speed vanishes at the boundary, where at rest relative to a moving obstacle the
    vehicle would ride along it. The barrier on the closing speed relative to each
    moving obstacle is the shaping's (:func:`.shaping.relative_barrier`).
    Tracking another vehicle that takes its share of the avoidance (reciprocity,
    :func:`vehicle_share`), the set point moves from the vehicle's velocity only by its
    share of the way to this one.
    """
    v_cmd, omega, along, vx, vy = thanh2018(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode,
                                            track, side, n_groups, d_t, scratch_f, scratch_i)
    if along and (mode == MODE_AVOID or mode == MODE_COAST) and track >= 0:
        ovx = OBS[i, track, OB_VX]
        ovy = OBS[i, track, OB_VY]
        if mode == MODE_AVOID and (ovx != 0.0 or ovy != 0.0):
            # past the obstacle, not along with it: the relative barrier keeps this safe
            v_cmd = max(v_cmd, P[i, P_REL_VMIN])
        if mode == MODE_COAST and (ovx != 0.0 or ovy != 0.0):
            # coasting past a moving obstacle, the relative course can drift back into its
            # cone (the vehicle's velocity lags the set point, and the radial barrier then
            # holds the speed along the heading at zero): steer back onto the edge
            a = scratch_f[SF_ALPHA, track]
            b = scratch_f[SF_HALF, track]
            if abs(a) < b:
                e = side * (b + P[i, P_MARGIN]) - a
                omega = P[i, P_K1] * math.sin(e) + P[i, P_K2] * e
        share = vehicle_share(OBS, i, track)
        if share < 1.0:
            # another vehicle that avoids too: this one makes its share of the change of
            # the relative velocity, from its own velocity towards the set point (the
            # other the rest); at one half, each takes half, as in ORCA
            return (share * v_cmd, omega, True, (1.0 - share) * X[i, X_VX] + share * ovx,
                    (1.0 - share) * X[i, X_VY] + share * ovy)
        return v_cmd, omega, True, ovx, ovy
    return v_cmd, omega, along, vx, vy


@jit
def apf_repulsion(px, py, ox, oy, R, rho0, eta):
    """FIRAS repulsion (Khatib 1986) of one boundary circle, as a velocity [m/s].

    rho = |p - o| - R is the clearance [m]; within rho0 [m] the term is
    eta (1/rho - 1/rho0) / rho^2 [m/s] along the outward normal (p - o) / |p - o|,
    and 0 beyond. Returns (vx, vy).
    """
    dx = px - ox
    dy = py - oy
    d = math.hypot(dx, dy)
    rho = d - R
    if rho >= rho0 or d < 1e-12:
        return 0.0, 0.0
    rho = max(rho, APF_MIN_CLEARANCE)
    mag = eta * (1.0 / rho - 1.0 / rho0) / (rho * rho)
    return mag * dx / d, mag * dy / d


@jit
def apf(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups, d_t,
        scratch_f, scratch_i):
    """Potential field (Khatib 1986): attraction v0 towards T (shrinking within
    stop_radius as on the paper's approach), plus the repulsion of every
    detected obstacle within D_detect; its direction is flown with the heading
    rate k1 sin(e) + k2 e of eq. 25 (e the heading error), its magnitude up to v0
    and slowed by cos(e) while the heading turns onto it."""
    v0 = P[i, P_V0]
    tx = TGT[i, 0]
    ty = TGT[i, 1]
    s, fx, fy = target_velocity(v0, P[i, P_KPPOS], px, py, tx, ty, d_t)
    for j in range(m):
        if scratch_i[SI_ACTIVE, j] != 0:
            R = OF[i, j, OF_R]
            rx, ry = apf_repulsion(px, py, OBS[i, j, OB_X], OBS[i, j, OB_Y], R,
                                   P[i, P_DDET] - R, P[i, P_APF_REP])
            fx += rx
            fy += ry
    f = math.hypot(fx, fy)
    if d_t <= P[i, P_ARRR] + 0.25 or mode == MODE_ARRIVED:
        return f, 0.0, False, fx, fy  # on T: hold position, as the approach does
    if f < 1e-9:
        return 0.0, 0.0, True, 0.0, 0.0
    e = wrap(math.atan2(fy, fx) - psi_m)
    _, omega = gain_law(e, 0.0, 0.0, P[i, P_K1], P[i, P_K2])
    return min(f, v0) * max(0.0, math.cos(e)), omega, True, 0.0, 0.0


@jit
def vo_time_to_collision(dx, dy, wx, wy, R):
    """When the relative velocity (wx, wy) [m/s] carries the vehicle into the circle of
    radius R [m] centred (dx, dy) [m] away from it: the time [s], 0 if inside and
    closing, inf if never. A velocity is in the velocity obstacle (Fiorini and
    Shiller 1998) with horizon tau when this time is at most tau."""
    c = dx * dx + dy * dy - R * R
    b = dx * wx + dy * wy  # closing rate times the distance
    if b <= 0.0:
        return math.inf
    if c <= 0.0:
        return 0.0
    a = wx * wx + wy * wy
    disc = b * b - a * c
    if disc < 0.0:
        return math.inf
    return (b - math.sqrt(disc)) / a


@jit
def vo(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups, d_t,
       scratch_f, scratch_i):
    """Velocity obstacles (Fiorini and Shiller 1998); see the module's docstring.

    Candidates: VO_HEADINGS headings evenly round the circle, each with speeds
    evenly in (0, v0] and the preferred velocity's projection on it, and rest.
    Admissible: outside the VO (horizon tau, circles widened by vo_margin) of
    every detected obstacle. The admissible candidate closest to the preferred
    velocity v0 towards T wins; with none, the one whose first contact is
    latest. The winner is flown as APF's is: heading rate k1 sin(e) + k2 e of
    eq. 25's form, speed slowed by cos(e), so that each guidance period asks
    only what the shaping's speed and turn limits allow. Within stop_radius of
    T, with the preferred velocity itself admissible, it is the set point (as
    on the approach).
    """
    active = scratch_i[SI_ACTIVE]  # one view for the many calls below
    v0 = P[i, P_V0]
    tau = P[i, P_VO_TAU]
    margin = P[i, P_VO_MARGIN]
    tx = TGT[i, 0]
    ty = TGT[i, 1]
    s, pvx, pvy = target_velocity(v0, P[i, P_KPPOS], px, py, tx, ty, d_t)
    ux = X[i, X_VX]
    uy = X[i, X_VY]
    if _vo_first_hit(OBS, OF, active, i, m, px, py, pvx, pvy, margin, ux, uy) > tau:
        best_vx = pvx
        best_vy = pvy
    else:
        best_cost = math.inf
        best_vx = 0.0
        best_vy = 0.0
        best_hit = _vo_first_hit(OBS, OF, active, i, m, px, py, 0.0, 0.0, margin, ux, uy)
        hit_vx = 0.0
        hit_vy = 0.0
        if best_hit > tau:
            best_cost = pvx * pvx + pvy * pvy
        for a in range(VO_HEADINGS):
            h = psi_m + 2.0 * math.pi * a / VO_HEADINGS
            ch = math.cos(h)
            sh = math.sin(h)
            for b in range(VO_SPEEDS + 1):
                if b < VO_SPEEDS:
                    sp = v0 * (b + 1) / VO_SPEEDS
                else:
                    sp = min(v0, max(0.0, pvx * ch + pvy * sh))
                vx = sp * ch
                vy = sp * sh
                hit = _vo_first_hit(OBS, OF, active, i, m, px, py, vx, vy, margin, ux, uy)
                if hit > tau:
                    cost = (vx - pvx) ** 2 + (vy - pvy) ** 2
                    if cost < best_cost:
                        best_cost = cost
                        best_vx = vx
                        best_vy = vy
                elif best_cost == math.inf and hit > best_hit:
                    best_hit = hit
                    hit_vx = vx
                    hit_vy = vy
        if best_cost == math.inf:
            best_vx = hit_vx
            best_vy = hit_vy
    f = math.hypot(best_vx, best_vy)
    if P[i, P_KPPOS] * d_t < v0 or mode == MODE_ARRIVED:  # within stop_radius
        if best_vx == pvx and best_vy == pvy:
            return s, 0.0, False, pvx, pvy
    if f < 1e-9:
        return 0.0, 0.0, True, 0.0, 0.0
    e = wrap(math.atan2(best_vy, best_vx) - psi_m)
    _, omega = gain_law(e, 0.0, 0.0, P[i, P_K1], P[i, P_K2])
    return f * max(0.0, math.cos(e)), omega, True, 0.0, 0.0


@jit
def _vo_first_hit(OBS, OF, active, i, m, px, py, vx, vy, margin, ux, uy):
    """Earliest time [s] the vehicle at velocity (vx, vy) meets a detected obstacle's
    boundary circle widened by margin [m]. Another vehicle that takes its share of the
    avoidance (:func:`vehicle_share`) is met as in a reciprocal velocity obstacle (van
    den Berg, Lin and Manocha 2008): the candidate is the vehicle's velocity (ux, uy)
    [m/s] moved by its share of the change, tested as the whole change."""
    first = math.inf
    for j in range(m):
        if active[j] != 0:
            wx = vx
            wy = vy
            share = vehicle_share(OBS, i, j)
            if share < 1.0:
                wx = ux + (vx - ux) / share
                wy = uy + (vy - uy) / share
            t_hit = vo_time_to_collision(OBS[i, j, OB_X] - px, OBS[i, j, OB_Y] - py,
                                         wx - OBS[i, j, OB_VX], wy - OBS[i, j, OB_VY],
                                         OF[i, j, OF_R] + margin)
            first = min(first, t_hit)
    return first


# ORCA's half-planes, one per detected obstacle, in the scratch rows after perception's
# (the escape's plan, which also uses them, never runs under a law without cones): the
# normal's angle [rad] and the offset c [m/s] of the permitted side {v : v . n >= c}
SF_ORCA_ANGLE = N_SF
SF_ORCA_OFFSET = N_SF + 1
# The fallback where the half-planes leave no velocity: candidates as the VO law's
ORCA_HEADINGS = 24
ORCA_SPEEDS = 4


@jit
def orca_line(dx, dy, wx, wy, r, tau, dt_ctrl):
    """The velocity obstacle's nearest boundary to the relative velocity (wx, wy) [m/s]
    of a circle of radius r [m] centred (dx, dy) [m] away, horizon tau [s] (ORCA, van
    den Berg et al. 2011, section 5.2): returns (ux, uy, nx, ny), u [m/s] the least
    change of the relative velocity that takes it to the boundary and n the boundary's
    outward normal there. Already inside the circle, the horizon is the guidance
    period dt_ctrl [s]: the change that separates them within it."""
    d2 = dx * dx + dy * dy
    r2 = r * r
    if d2 <= r2:
        cx = wx - dx / dt_ctrl
        cy = wy - dy / dt_ctrl
        cl = math.hypot(cx, cy)
        if cl < 1e-12:  # no way out is better than another: straight away from the centre
            dl = max(math.sqrt(d2), 1e-12)
            return -dx / dl * r / dt_ctrl, -dy / dl * r / dt_ctrl, -dx / dl, -dy / dl
        nx = cx / cl
        ny = cy / cl
        return (r / dt_ctrl - cl) * nx, (r / dt_ctrl - cl) * ny, nx, ny
    # the truncated cone: the cutoff disc (centre d / tau, radius r / tau) and two legs
    cx = wx - dx / tau
    cy = wy - dy / tau
    c2 = cx * cx + cy * cy
    along = cx * dx + cy * dy
    if along < 0.0 and along * along > r2 * c2:
        # nearest the cutoff arc, the part of the boundary facing the origin
        cl = math.sqrt(c2)
        nx = cx / cl
        ny = cy / cl
        return (r / tau - cl) * nx, (r / tau - cl) * ny, nx, ny
    leg = math.sqrt(d2 - r2)
    if dx * wy - dy * wx > 0.0:
        # the leg counterclockwise of the centre's bearing: the bearing turned by
        # +asin(r / |d|); the cone lies clockwise of it, so outwards is counterclockwise
        ex = (dx * leg - dy * r) / d2
        ey = (dx * r + dy * leg) / d2
        nx = -ey
        ny = ex
    else:
        ex = (dx * leg + dy * r) / d2
        ey = (-dx * r + dy * leg) / d2
        nx = ey
        ny = -ex
    s = wx * ex + wy * ey
    return s * ex - wx, s * ey - wy, nx, ny


@jit
def _orca_solve(scratch_f, k_lines, vmax, pvx, pvy):
    """The velocity closest to (pvx, pvy) [m/s] within speed vmax and the first k_lines
    half-planes (an incremental two-dimensional linear program); (vx, vy, True), or
    (0, 0, False) when they leave none."""
    vx = pvx
    vy = pvy
    sp = math.hypot(vx, vy)
    if sp > vmax:
        vx *= vmax / sp
        vy *= vmax / sp
    for k in range(k_lines):
        a = scratch_f[SF_ORCA_ANGLE, k]
        nx = math.cos(a)
        ny = math.sin(a)
        c = scratch_f[SF_ORCA_OFFSET, k]
        if vx * nx + vy * ny >= c - 1e-12:
            continue
        # the best point on the line v . n = c: q + t e, q = c n, e along the line
        qx = c * nx
        qy = c * ny
        ex = -ny
        ey = nx
        # within the speed limit: |q + t e|^2 <= vmax^2 (q . e = 0)
        disc = vmax * vmax - c * c
        if disc < 0.0:
            return 0.0, 0.0, False
        t_lo = -math.sqrt(disc)
        t_hi = -t_lo
        for j in range(k):
            b = scratch_f[SF_ORCA_ANGLE, j]
            mx = math.cos(b)
            my = math.sin(b)
            denom = ex * mx + ey * my
            rhs = scratch_f[SF_ORCA_OFFSET, j] - (qx * mx + qy * my)
            if abs(denom) < 1e-12:
                if rhs > 1e-12:
                    return 0.0, 0.0, False  # parallel, and this line lies outside that one
                continue
            if denom > 0.0:
                t_lo = max(t_lo, rhs / denom)
            else:
                t_hi = min(t_hi, rhs / denom)
            if t_lo > t_hi:
                return 0.0, 0.0, False
        t = min(t_hi, max(t_lo, (pvx - qx) * ex + (pvy - qy) * ey))
        vx = qx + t * ex
        vy = qy + t * ey
    return vx, vy, True


@jit
def _orca_least_violation(scratch_f, k_lines, vmax, psi_m):
    """Where the half-planes leave no velocity: the candidate (headings evenly round the
    circle, speeds evenly up to vmax, and rest) whose worst violation is the least."""
    best = -math.inf
    bx = 0.0
    by = 0.0
    for a in range(ORCA_HEADINGS):
        h = psi_m + 2.0 * math.pi * a / ORCA_HEADINGS
        for b in range(ORCA_SPEEDS + 1):
            sp = vmax * b / ORCA_SPEEDS
            vx = sp * math.cos(h)
            vy = sp * math.sin(h)
            worst = math.inf
            for k in range(k_lines):
                g = scratch_f[SF_ORCA_ANGLE, k]
                worst = min(worst, vx * math.cos(g) + vy * math.sin(g) - scratch_f[SF_ORCA_OFFSET, k])
            if worst > best:  # rest (b = 0) is the same candidate at every heading
                best = worst
                bx = vx
                by = vy
    return bx, by


@jit
def orca(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups, d_t,
         scratch_f, scratch_i):
    """ORCA (van den Berg, Guy, Lin and Manocha 2011), in this vehicle's dynamics.

    For each detected obstacle (its boundary circle at the vehicle's altitude widened
    by vo_margin, its velocity, horizon vo_horizon): the least change u of the relative
    velocity that leaves its velocity obstacle (:func:`orca_line`), and the half-plane of
    velocities {v : (v - (v_now + share u)) . n >= 0}, share one half for another vehicle
    that does the same (reciprocity, :func:`vehicle_share`) and all of it for an
    obstacle. The velocity closest to the preferred one (v0 towards T, slowing within
    stop_radius) within them and within v0 is the velocity set point; where they leave
    none, the one that violates them least. The heading turns towards it with the
    heading gain of eq. 43.
    """
    v0 = P[i, P_V0]
    tau = P[i, P_VO_TAU]
    margin = P[i, P_VO_MARGIN]
    dt_ctrl = P[i, P_DT] * P[i, P_CTRL_EVERY]
    ux = X[i, X_VX]
    uy = X[i, X_VY]
    s, pvx, pvy = target_velocity(v0, P[i, P_KPPOS], px, py, TGT[i, 0], TGT[i, 1], d_t)
    k_lines = 0
    for j in range(m):
        if scratch_i[SI_ACTIVE, j] == 0 or OF[i, j, OF_R] <= 0.0:
            continue
        ovx = OBS[i, j, OB_VX]
        ovy = OBS[i, j, OB_VY]
        cx, cy, nx, ny = orca_line(OBS[i, j, OB_X] - px, OBS[i, j, OB_Y] - py, ux - ovx,
                                   uy - ovy, OF[i, j, OF_R] + margin, tau, dt_ctrl)
        share = vehicle_share(OBS, i, j)
        scratch_f[SF_ORCA_ANGLE, k_lines] = math.atan2(ny, nx)
        scratch_f[SF_ORCA_OFFSET, k_lines] = (ux + share * cx) * nx + (uy + share * cy) * ny
        k_lines += 1
    vx, vy, found = _orca_solve(scratch_f, k_lines, v0, pvx, pvy)
    if not found:
        vx, vy = _orca_least_violation(scratch_f, k_lines, v0, psi_m)
    speed = math.hypot(vx, vy)
    omega = 0.0
    if speed > 0.1 and d_t > P[i, P_ARRR] + 0.25 and mode != MODE_ARRIVED:
        omega = P[i, P_KPHEAD] * wrap(math.atan2(vy, vx) - psi_m)
    return speed, omega, False, vx, vy


@jit
def law(kind, X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups, d_t,
        scratch_f, scratch_i):
    """The set point of law ``kind`` (``LAW_*``); see the module's docstring. The
    escape's set point (:func:`.escape.follow`) is the same for every law, and
    :func:`.pipeline.guidance` asks it, not this, while the escape is engaged."""
    # one branch per law; numba compiles the calls inline, with no indirection
    if kind == LAW_RELATIVE:
        return thanh2018_relative(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side,
                                  n_groups, d_t, scratch_f, scratch_i)
    if kind == LAW_APF:
        return apf(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups, d_t,
                   scratch_f, scratch_i)
    if kind == LAW_VO:
        return vo(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups, d_t,
                  scratch_f, scratch_i)
    if kind == LAW_ORCA:
        return orca(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups,
                    d_t, scratch_f, scratch_i)
    return thanh2018(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups,
                     d_t, scratch_f, scratch_i)
