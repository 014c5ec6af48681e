"""Perception at one guidance update: each obstacle's cone, detection, groups.

The stages share per-update scratch rows (one entry per obstacle or group);
their indices are named here, where they are filled.
"""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import (
    CONE_ALPHA,
    CONE_ARMED,
    CONE_GROUP,
    CONE_HALF,
    CONE_ORDER,
    CONE_REL,
    GROUP_LEFT,
    GROUP_LOWER,
    GROUP_RIGHT,
    GROUP_UPPER,
    cone_at,
    group_cones,
    in_arc,
    wrap,
)
from ..layout import (
    EVT_DETECT,
    MOTION_STATIC,
    OB_MOTION,
    OB_R,
    OB_VX,
    OB_VY,
    OB_X,
    OB_Y,
    OF_ALPHA,
    OF_BETA,
    OF_D3,
    OF_DT,
    OF_LOOK_DT,
    OF_LOOK_X,
    OF_LOOK_Y,
    OF_PSI_MO,
    OF_R,
    OF_RB,
    OI_CLEARED,
    OI_DETECTED,
    OI_SIDE_MEM,
    P_DACT,
    P_DDET,
    P_RMC,
    X_PSI,
    X_X,
    X_Y,
    X_Z,
)
from ..sections import band_section
from .events import event

__all__ = ["observe_obstacle", "observe", "observe_all", "relative_alpha", "far_from", "perceive"]

# Float scratch rows (those :func:`..geometry.group_cones` works on are its rows):
# per obstacle j ...
SF_REL = CONE_REL  # bearing relative to the heading, -alpha [rad] (positive: left)
SF_HALF = CONE_HALF  # cone half-angle beta [rad]
SF_ALPHA = CONE_ALPHA  # collision-detection angle alpha [rad]
# ... and per group g
SF_LOWER = GROUP_LOWER  # right edge of the merged cone, relative to the heading [rad]
SF_UPPER = GROUP_UPPER  # left edge [rad]
SF_GMIN_DT = 5  # nearest member's Dt [m]
SF_ALPHA_C = 6  # per obstacle: alpha of the course (velocity direction) [rad]
SF_FAR_CLEAR = 7  # per obstacle skipped as far: a lower bound on its clearance [m]
N_SF = 8
# Int scratch rows: per obstacle j ...
SI_ACTIVE = 0  # detected
SI_ORDER = CONE_ORDER  # group_cones' sort order
SI_GROUP = CONE_GROUP  # group of obstacle j, -1 for none
# ... and per group g
SI_LEFT = GROUP_LEFT  # member whose left edge is the group's (N_1)
SI_RIGHT = GROUP_RIGHT  # member whose right edge is the group's (P_n)
SI_ARMED = CONE_ARMED  # per obstacle: detected and not beyond T, so it can be avoided (grouped)
SI_FAR = 6  # per obstacle: skipped, beyond the sensor until the vehicle has flown further
N_SI = 7

# A detected obstacle is forgotten (side memory cleared) this far beyond D_detect [m].
DETECT_HYSTERESIS = 1.0
# Above this speed the course (velocity direction) is defined and the cone tests that
# decide safety use it as well as the heading [m/s].
COURSE_MIN_SPEED = 0.3
# The distance bound of a skipped obstacle is kept this much on the safe side, far
# above the rounding of the distances it compares [m].
FAR_TOLERANCE = 1e-6


@jit
def observe_obstacle(OBS, OI, OF, P, i, j, px, py, pz, psi_m, d_detect, z_lo, z_hi, drift):
    """Geometry of obstacle j as vehicle i sees it at (px, py, pz) [m], into OF;
    returns (range, alpha, beta, Rs).

    The planar law sees the obstacle's section at the vehicle's altitude, or its
    widest over the altitude band [z_lo, z_hi] [m] the vehicle is about to sweep
    (:func:`~quadavoid_app.core.sections.band_section`; ``drift`` [m], the way it
    may fly meanwhile), a circle of radius Rs; the
    range compared with D_detect is the 3D one, and is infinite where the
    plane misses the obstacle. Beyond the sensor (not detected, farther than
    D_detect) the angles are NaN, and the trigonometry is skipped.
    """
    dx = OBS[i, j, OB_X] - px
    dy = OBS[i, j, OB_Y] - py
    dt = math.hypot(dx, dy)
    R, d3, RB = band_section(OBS, i, j, dt, pz, z_lo, z_hi, drift, P[i, P_RMC])
    rng = d3 if R > 0.0 else math.inf
    if R <= 0.0 or (OI[i, j, OI_DETECTED] == 0 and rng > d_detect and dt > R):
        psi_mo = math.nan
        alpha = math.nan
        beta = math.nan
    else:
        # the cone from the distance at hand: one hypot per obstacle, not two
        psi_mo, alpha, beta = cone_at(dx, dy, dt, psi_m, R)
    OF[i, j, OF_DT] = dt
    OF[i, j, OF_ALPHA] = alpha
    OF[i, j, OF_BETA] = beta
    OF[i, j, OF_PSI_MO] = psi_mo
    OF[i, j, OF_R] = R
    OF[i, j, OF_D3] = d3
    OF[i, j, OF_RB] = RB
    return rng, alpha, beta, R


@jit
def observe_all(OBS, OI, OF, P, i, m, px, py, pz, psi_m):
    """Every obstacle's geometry (OF) as vehicle i sees it at (px, py, pz) [m], at its
    altitude: what the monitors measure (:func:`.monitor.check_contact`)."""
    for j in range(m):
        observe_obstacle(OBS, OI, OF, P, i, j, px, py, pz, psi_m, P[i, P_DDET], pz, pz, 0.0)


@jit
def observe(X, P, OBS, NOBS, OI, OF):
    """Refresh every vehicle's obstacle geometry (OF) where it stands, without
    advancing time or deciding anything: for showing an edit made while paused."""
    for i in range(X.shape[0]):
        psi_m = wrap(X[i, X_PSI])
        for j in range(NOBS[i]):
            observe_obstacle(OBS, OI, OF, P, i, j, X[i, X_X], X[i, X_Y], X[i, X_Z], psi_m,
                             P[i, P_DDET], X[i, X_Z], X[i, X_Z], 0.0)


@jit
def relative_alpha(alpha, psi_m, psi_mo, vx, vy, ovx, ovy):
    """alpha [rad] of the cone on the relative velocity (Chakravarthy and Ghose 1998):
    the angle of the course of (vx - ovx, vy - ovy) [m/s] to the bearing psi_mo.

    For an obstacle at rest (or no relative motion) it is the heading's alpha, as given.
    """
    if ovx == 0.0 and ovy == 0.0:
        return alpha
    wx = vx - ovx
    wy = vy - ovy
    if wx * wx + wy * wy < 1e-12:
        return alpha
    return wrap(math.atan2(wy, wx) - psi_mo)


@jit
def far_from(P, OBS, OI, OF, i, j, px, py):
    """A lower bound on obstacle j's clearance [m] if it is sure to be beyond the sensor
    from (px, py) [m] without measuring it, else -1.

    Where the vehicle last measured a static, undetected obstacle it was OF_LOOK_DT
    away in the plane; having flown less than f = OF_LOOK_DT - max(D_detect, R_B)
    from there, the planar distance is more than max(D_detect, R_B) (the triangle
    inequality), so the 3D range is beyond D_detect and the plane's section is not
    reached: :func:`observe_obstacle` would find it out of sight. Its clearance is
    then at least OF_LOOK_DT - R_B less the way flown."""
    if OI[i, j, OI_DETECTED] != 0 or OBS[i, j, OB_MOTION] != MOTION_STATIC:
        return -1.0
    rb = P[i, P_RMC] + OBS[i, j, OB_R]
    free = OF[i, j, OF_LOOK_DT] - max(P[i, P_DDET], rb) - FAR_TOLERANCE
    if free <= 0.0:
        return -1.0
    fx = px - OF[i, j, OF_LOOK_X]
    fy = py - OF[i, j, OF_LOOK_Y]
    flown2 = fx * fx + fy * fy
    if flown2 >= free * free:
        return -1.0
    return OF[i, j, OF_LOOK_DT] - rb - math.sqrt(flown2) - FAR_TOLERANCE


@jit
def _looked(OF, i, j, px, py):
    """Obstacle j, just measured from (px, py) [m]: the distance bound starts here."""
    OF[i, j, OF_LOOK_X] = px
    OF[i, j, OF_LOOK_Y] = py
    OF[i, j, OF_LOOK_DT] = OF[i, j, OF_DT]


@jit
def perceive(CI, P, OBS, NOBS, OI, OF, EV, i, t, px, py, pz, psi_m, psi_c, moving, d_t,
             relative, vx, vy, skip_far, scratch_f, scratch_i, z_lo, z_hi, drift):
    """Every obstacle's cone from (px, py, pz) [m] at heading psi_m [rad], detection
    (with its event), and the armed cones merged into groups on the circle.
    Each obstacle is seen over the altitude band [z_lo, z_hi] [m] (drift [m]: see
    :func:`observe_obstacle`).

    An obstacle is armed (can be avoided) when detected and not beyond T: an
    obstacle whose nearest point is farther than T (Dt - R > d_t [m]) cannot be
    in the way of the straight flight that ends on T.

    Args:
        psi_c: Course (velocity direction) [rad]; used when ``moving``.
        relative: The cone of a moving obstacle is tested against the velocity
            relative to it, the vehicle's being (vx, vy) [m/s]; alpha is then the
            relative course's angle to the bearing, expressed, like the heading's,
            as an offset the grouping and the law use unchanged (and the course's
            alpha of that obstacle is the same).
        skip_far: Obstacles sure to be beyond the sensor (:func:`far_from`) are not
            measured: their OF_DT and OF_D3 read inf ("not measured"), their
            angles NaN (out of sight), their section as it was, while everything the guidance
            decides is what measuring them would give (the least clearance too).
            For fleets that log and draw no per-obstacle distances (batches).

    Fills the scratch rows named above. Returns (number of groups, the group
    whose merged cone holds the heading, or the course, within D_active, or -1).
    """
    d_detect = P[i, P_DDET]
    d_active = P[i, P_DACT]
    m = NOBS[i]
    # the scratch rows are indexed in place: no view of them per update
    n_far = 0
    for j in range(m):
        scratch_i[SI_FAR, j] = 0
        if skip_far:
            bound = far_from(P, OBS, OI, OF, i, j, px, py)
            if bound >= 0.0:
                # out of sight, as measuring would find it: no angles, not detected, not armed
                OF[i, j, OF_DT] = math.inf
                OF[i, j, OF_D3] = math.inf
                OF[i, j, OF_ALPHA] = math.nan
                OF[i, j, OF_BETA] = math.nan
                OF[i, j, OF_PSI_MO] = math.nan
                scratch_f[SF_REL, j] = math.nan
                scratch_f[SF_HALF, j] = math.nan
                scratch_f[SF_ALPHA, j] = math.nan
                scratch_f[SF_ALPHA_C, j] = math.nan
                scratch_f[SF_FAR_CLEAR, j] = bound
                scratch_i[SI_ACTIVE, j] = 0
                scratch_i[SI_ARMED, j] = 0
                scratch_i[SI_FAR, j] = 1
                n_far += 1
                continue
        rng, alpha, beta, R = observe_obstacle(OBS, OI, OF, P, i, j, px, py, pz, psi_m,
                                               d_detect, z_lo, z_hi, drift)
        if skip_far and alpha != alpha:  # measured out of sight: skipped from here on
            _looked(OF, i, j, px, py)
        alpha_c = wrap(psi_c - OF[i, j, OF_PSI_MO]) if moving and alpha == alpha else alpha
        if relative and alpha == alpha:  # not NaN: within the sensor
            ovx = OBS[i, j, OB_VX]
            ovy = OBS[i, j, OB_VY]
            alpha = relative_alpha(alpha, psi_m, OF[i, j, OF_PSI_MO], vx, vy, ovx, ovy)
            OF[i, j, OF_ALPHA] = alpha
            if ovx != 0.0 or ovy != 0.0:
                alpha_c = alpha
        if OI[i, j, OI_DETECTED] == 0 and rng <= d_detect:
            OI[i, j, OI_DETECTED] = 1
            event(EV, CI, i, t, EVT_DETECT, j, rng, 0)
        elif OI[i, j, OI_DETECTED] != 0 and rng > d_detect + DETECT_HYSTERESIS:
            OI[i, j, OI_DETECTED] = 0
            OI[i, j, OI_SIDE_MEM] = 0
            OI[i, j, OI_CLEARED] = 0
        scratch_f[SF_REL, j] = -alpha
        scratch_f[SF_HALF, j] = beta
        scratch_f[SF_ALPHA, j] = alpha
        scratch_f[SF_ALPHA_C, j] = alpha_c
        scratch_i[SI_ACTIVE, j] = OI[i, j, OI_DETECTED]
        armed = OI[i, j, OI_DETECTED] != 0 and OF[i, j, OF_DT] - R <= d_t
        scratch_i[SI_ARMED, j] = 1 if armed else 0
    for j in range(m, OBS.shape[1]):  # the fleet's obstacle slots (the rows run on: the plan's)
        scratch_i[SI_ACTIVE, j] = 0
        scratch_i[SI_ARMED, j] = 0
    if n_far > 0:
        _measure_nearest_far(P, OBS, OI, OF, i, m, px, py, pz, psi_m, d_detect, scratch_f,
                             scratch_i, z_lo, z_hi, drift)

    # in the scratch rows in place: no view of them per update
    n_groups = group_cones(scratch_f, scratch_i, m)
    for g in range(n_groups):
        scratch_f[SF_GMIN_DT, g] = math.inf
    for j in range(m):
        g = scratch_i[SI_GROUP, j]
        if g >= 0 and OF[i, j, OF_DT] < scratch_f[SF_GMIN_DT, g]:
            scratch_f[SF_GMIN_DT, g] = OF[i, j, OF_DT]

    rel_c = wrap(psi_c - psi_m)
    threat = -1
    for g in range(n_groups):
        lo = scratch_f[SF_LOWER, g]
        hi = scratch_f[SF_UPPER, g]
        if scratch_f[SF_GMIN_DT, g] <= d_active and (in_arc(0.0, lo, hi)
                                                     or (moving and in_arc(rel_c, lo, hi))):
            threat = g
    return n_groups, threat


@jit
def _measure_nearest_far(P, OBS, OI, OF, i, m, px, py, pz, psi_m, d_detect, scratch_f,
                         scratch_i, z_lo, z_hi, drift):
    """Measure the skipped obstacles that could hold the least clearance, until the
    least of the measured ones is at most every skipped one's lower bound: the
    monitor's least clearance (:func:`.monitor.check_contact`, over OF_D3 - OF_RB,
    inf for a skipped one) is then the one measuring all of them gives."""
    least = math.inf
    for j in range(m):
        if scratch_i[SI_FAR, j] == 0:
            least = min(least, OF[i, j, OF_D3] - OF[i, j, OF_RB])
    while True:
        k = -1
        bound = least
        for j in range(m):
            if scratch_i[SI_FAR, j] != 0 and scratch_f[SF_FAR_CLEAR, j] < bound:
                bound = scratch_f[SF_FAR_CLEAR, j]
                k = j
        if k < 0:
            return
        observe_obstacle(OBS, OI, OF, P, i, k, px, py, pz, psi_m, d_detect, z_lo, z_hi, drift)
        _looked(OF, i, k, px, py)
        scratch_i[SI_FAR, k] = 0
        least = min(least, OF[i, k, OF_D3] - OF[i, k, OF_RB])
