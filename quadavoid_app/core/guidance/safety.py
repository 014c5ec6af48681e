"""The safety layer, beyond the paper: the last stage of a guidance update.

Every law and the shaping decide a velocity set point from what the planar
guidance sees; nothing there asks whether the vehicle, flying it, could still
stop before it met an obstacle. With ``controller.safety = "brake"`` this stage
asks that, at every update, against the true shapes of every obstacle row
(spheres, cylinders, a mesh's covering columns; at rest or moving at their
velocity now), in 3D:

1. If the vehicle held the set point for one more update and then braked at
   full authority, would the braking path keep ``SAFETY_MARGIN`` of clearance?
   If so, the set point passes unchanged (every run that never comes close
   computes exactly what it computed without this stage).
2. If not, it compares the ways out from where the vehicle is now: braking
   (horizontally at the tilt limit, vertically at the climb limits), turning
   away while braking (the acceleration 45 or 90 degrees off the velocity, to
   either side), and holding the velocity, each flown ahead on the stopping
   model below until it has stopped, and takes the one that keeps the most
   clearance (braking when it keeps as much as any).

The braking is the inner loop's full authority: the velocity set point goes
to zero (or, turning, stays at the velocity) and the acceleration feedforward
asks for the whole tilt-limited acceleration, which the velocity loop's gain
(2.5/s) and the shaping's 1 m/s^2 would otherwise deny an emergency; the
climb-rate set point is held at zero through the bounds CF_VZ_MIN and CF_VZ_MAX
the inner loop obeys.

The stopping model is the one measured on the vehicle's model by
``benchmarks/bench_stopping.py`` (full brakes from 1-5 m/s, from level flight
at a steady speed): the braking path is a dead time at the speed held, then a
constant deceleration, d_stop(v) = STOP_DELAY v + v^2 / (2 STOP_EFFICIENCY g
tan(max_tilt)); vertically the same with CLIMB_STOP_DELAY and CLIMB_STOP_DECEL.
"""

from __future__ import annotations

import math

from .._compile import jit
from ..layout import (
    CF_AFFX,
    CF_AFFY,
    CF_SAFE_N,
    CF_SAFE_T,
    CF_SPEED_CMD,
    CF_VSPX,
    CF_VSPY,
    CF_VZ_MAX,
    CF_VZ_MIN,
    CF_ZCEIL,
    CF_ZFLOOR,
    OB_BASE,
    OB_R,
    OB_SHAPE,
    OB_TOP,
    OB_VX,
    OB_VY,
    OB_VZ,
    OB_X,
    OB_Y,
    OB_Z,
    OF_D3,
    OF_RB,
    P_CTRL_EVERY,
    P_DT,
    P_G,
    P_KPALT,
    P_KPCLIMB,
    P_KPV,
    P_MAXCLIMB,
    P_RMC,
    P_TAN_TILT,
    SHAPE_CYLINDER,
    X_VX,
    X_VY,
    X_VZ,
    X_X,
    X_Y,
    X_Z,
)

__all__ = [
    "STOP_DELAY",
    "STOP_EFFICIENCY",
    "STOP_CREEP",
    "CLIMB_STOP_DELAY",
    "CLIMB_STOP_DECEL",
    "SAFETY_MARGIN",
    "BRAKE_GAIN",
    "brake",
    "brake_decel",
    "stopping_distance",
    "climb_stopping_distance",
    "safety",
]

# --- the stopping model, measured (benchmarks/bench_stopping.py, results/stopping.json) --
STOP_DELAY = 0.0945
"""Dead time of a full brake from level flight [s]: the vehicle tilts back before it
decelerates. Fitted on the model by benchmarks/bench_stopping.py."""
STOP_EFFICIENCY = 0.990
"""Mean deceleration of a full brake as a fraction of g tan(max_tilt) [-]. Fitted on the
model by benchmarks/bench_stopping.py."""
STOP_CREEP = 0.150
"""Below about 0.6 m/s a full brake carries the vehicle STOP_CREEP x v [s x m/s]: the
brake's landing on zero speed (BRAKE_GAIN) and the time to tilt back dominate its
deceleration, so the quadratic fit above falls short by up to a third (measured by
benchmarks/bench_stopping.py --speeds 0.05,0.1,0.2,0.3,0.5,0.7: 0.150 v within 1.2 mm)."""
CLIMB_STOP_DELAY = 0.187
"""Dead time of a vertical stop (climb-rate set point held at 0) [s]. Fitted on the model
by benchmarks/bench_stopping.py."""
CLIMB_STOP_DECEL = 17.3
"""Mean deceleration of a vertical stop [m/s^2] (the climb loop is limited to g / 2).
Fitted on the model by benchmarks/bench_stopping.py."""

# --- the layer's choices ---------------------------------------------------------
SAFETY_MARGIN = 0.05
"""Clearance [m] a braking path must keep for the laws' set point to pass unchanged:
above the stopping model's error (a few cm on the fit, bench_stopping.py)."""
KEEP_FRACTION = 0.05
"""Nearer than SAFETY_MARGIN / KEEP_FRACTION (1 m), a brake must keep this fraction of
the clearance there is now [-]: the stopping model's error scales with how near the
brake comes, and a vehicle that flies the edge of a law's cone passes an obstacle within
millimetres, on a brake path that keeps most of them (a tangent). The layer engages only
where the brake would go inside the obstacle, or within what the model's error could
hide: measured on brakes flown from law-alone clutter flight near obstacles (the real
brake against the model, docs/method.md), every brake the model kept outside by at
least this fraction stayed outside."""
BRAKE_GAIN = 8.0
"""While braking the acceleration asked is BRAKE_GAIN x speed [1/s] up to the tilt
limit: full authority until the last decimetres per second, then a landing on zero
speed the attitude loop (poles near 20 rad/s) can follow without reversing."""
SAMPLE_STEP = 0.04
"""The ways out are flown ahead in steps over which nothing moves more than this [m]
relative to an obstacle; a step's clearance is counted less half a step."""
MAX_SAMPLES = 64
"""At most this many steps per way out."""
HOLD_TIME = 0.3
"""A way out is flown ahead for its stop and this much longer [s] (a moving obstacle
can still arrive on a vehicle at rest)."""

# the ways out: 0 brake, 1 brake and keep the climb, 2-5 turn (the acceleration at
# +45, -45, +90, -90 deg from straight back), 6 hold the velocity, 7 stop closing on
# the nearest obstacle and keep the rest of the velocity (slide along it)
_N_WAYS = 8
_WAY_HOLD = 6
_WAY_SLIDE = 7


@jit
def brake_decel(P, i):
    """Mean deceleration of a full horizontal brake [m/s^2]: STOP_EFFICIENCY g tan(tilt)."""
    return STOP_EFFICIENCY * P[i, P_G] * P[i, P_TAN_TILT]


@jit
def stopping_distance(v, g, tan_tilt):
    """d_stop(v) [m]: how far a full brake from level flight at speed v [m/s] carries the
    vehicle, g [m/s^2] and tan_tilt the tangent of the tilt limit, on the measured model
    STOP_DELAY v + v^2 / (2 STOP_EFFICIENCY g tan_tilt), and at least STOP_CREEP v (the
    slow brake's landing)."""
    return max(STOP_DELAY * v + v * v / (2.0 * STOP_EFFICIENCY * g * tan_tilt), STOP_CREEP * v)


@jit
def climb_stopping_distance(vz):
    """How far a vertical stop from climb (or sink) rate |vz| [m/s] carries the vehicle
    [m], on the measured model CLIMB_STOP_DELAY |vz| + vz^2 / (2 CLIMB_STOP_DECEL)."""
    w = abs(vz)
    return CLIMB_STOP_DELAY * w + w * w / (2.0 * CLIMB_STOP_DECEL)


@jit
def _travel(v, t, delay, decel, stops):
    """Distance [m] covered along a velocity of speed v >= 0 [m/s] after t [s]: held for
    ``delay`` [s] and then, if ``stops``, slowed at ``decel`` [m/s^2] to rest; else held."""
    if not stops or t <= delay:
        return v * t
    tau = t - delay
    t_stop = v / decel
    if tau >= t_stop:
        return v * delay + 0.5 * v * t_stop
    return v * delay + v * tau - 0.5 * decel * tau * tau


@jit
def _speed_of(OBS, i, j):
    """A bound on how fast obstacle row j moves [m/s] (0 at rest)."""
    return abs(OBS[i, j, OB_VX]) + abs(OBS[i, j, OB_VY]) + abs(OBS[i, j, OB_VZ])


@jit
def _clearance(OBS, i, j, x, y, z, t, r_mc):
    """Clearance [m] between the vehicle at (x, y, z) [m] and obstacle row j moved on at
    its velocity for t [s] (negative inside): the true sphere or cylinder."""
    ox = OBS[i, j, OB_X] + OBS[i, j, OB_VX] * t
    oy = OBS[i, j, OB_Y] + OBS[i, j, OB_VY] * t
    dz_ob = OBS[i, j, OB_VZ] * t
    r = OBS[i, j, OB_R]
    dx = x - ox
    dy = y - oy
    if OBS[i, j, OB_SHAPE] == SHAPE_CYLINDER:
        h = max(0.0, math.sqrt(dx * dx + dy * dy) - r)
        v = max(0.0, OBS[i, j, OB_BASE] + dz_ob - z, z - OBS[i, j, OB_TOP] - dz_ob)
        if v <= 0.0:
            return h - r_mc
        return math.sqrt(h * h + v * v) - r_mc
    dz = z - OBS[i, j, OB_Z] - dz_ob
    return math.sqrt(dx * dx + dy * dy + dz * dz) - r - r_mc


@jit
def _segment_clearance(OBS, i, j, x, y, ux, uy, d, z_lo, z_hi, r_mc):
    """A lower bound [m] on the clearance between static obstacle row j and the vehicle
    swept along the segment from (x, y) [m] over d [m] along the unit (ux, uy), its
    altitude anywhere within [z_lo, z_hi] [m] meanwhile: the nearest the segment comes
    to the centre or axis, with the nearest altitude of the band (exact for a level
    segment, z_lo = z_hi; no sampling)."""
    dx = OBS[i, j, OB_X] - x
    dy = OBS[i, j, OB_Y] - y
    s = min(d, max(0.0, dx * ux + dy * uy))  # the segment's point nearest the axis or centre
    ex = dx - s * ux
    ey = dy - s * uy
    r = OBS[i, j, OB_R]
    if OBS[i, j, OB_SHAPE] == SHAPE_CYLINDER:
        h = max(0.0, math.sqrt(ex * ex + ey * ey) - r)
        v = max(0.0, OBS[i, j, OB_BASE] - z_hi, z_lo - OBS[i, j, OB_TOP])
        if v <= 0.0:
            return h - r_mc
        return math.sqrt(h * h + v * v) - r_mc
    dz = max(0.0, OBS[i, j, OB_Z] - z_hi, z_lo - OBS[i, j, OB_Z])
    return math.sqrt(ex * ex + ey * ey + dz * dz) - r - r_mc


@jit
def _way_reach(P, i, s_h, s_z, way):
    """How far the vehicle can get on way out ``way`` from speeds s_h (horizontal) and
    s_z (vertical) [m/s], and the way's horizon [s]: (distance [m], horizon [s])."""
    a_b = brake_decel(P, i)
    stops_v = way != 1 and way != _WAY_HOLD
    t_v = CLIMB_STOP_DELAY + s_z / CLIMB_STOP_DECEL if stops_v else 0.0
    horizon = HOLD_TIME + max(STOP_DELAY + s_h / a_b, t_v)
    d_v = climb_stopping_distance(s_z) if stops_v else s_z * horizon
    if way <= 1:
        d_h = stopping_distance(s_h, P[i, P_G], P[i, P_TAN_TILT])
    elif way == _WAY_HOLD or way == _WAY_SLIDE:
        d_h = s_h * horizon
    else:
        d_h = s_h * horizon + 0.5 * a_b * horizon * horizon
    return d_h + d_v, horizon


@jit
def _way_clearance(OBS, OF, P, i, m, offset, px, py, pz, vx, vy, vz, way, nx, ny):
    """Least clearance [m] over the way out ``way`` flown ahead from (px, py, pz) [m] at
    velocity (vx, vy, vz) [m/s] (``offset`` [m] from where OF was measured), against every
    row it could reach. A brake among obstacles at rest is a segment, measured exactly
    (with the nearest altitude its vertical stop passes: :func:`_segment_clearance`);
    otherwise the way is flown in steps and each step's clearance counts half a step's
    relative motion less. (nx, ny): the unit normal out of the
    nearest obstacle, for the slide."""
    r_mc = P[i, P_RMC]
    a_b = brake_decel(P, i)
    s_h = math.sqrt(vx * vx + vy * vy)
    ux = vx / s_h if s_h > 1e-9 else 1.0
    uy = vy / s_h if s_h > 1e-9 else 0.0
    s_z = abs(vz)
    d_way, horizon = _way_reach(P, i, s_h, s_z, way)
    w_ob = 0.0
    for j in range(m):
        w_j = _speed_of(OBS, i, j)
        if OF[i, j, OF_D3] - OF[i, j, OF_RB] <= offset + d_way + w_j * horizon + SAFETY_MARGIN:
            w_ob = max(w_ob, w_j)
    least = math.inf
    if way == 0 and w_ob == 0.0:
        # the brake among obstacles at rest: a straight segment, while the climb or sink
        # stops within its own stopping distance (the altitude anywhere in between)
        d = stopping_distance(s_h, P[i, P_G], P[i, P_TAN_TILT])
        z_end = pz + (1.0 if vz >= 0.0 else -1.0) * climb_stopping_distance(vz)
        z_lo = min(pz, z_end)
        z_hi = max(pz, z_end)
        for j in range(m):
            if OF[i, j, OF_D3] - OF[i, j, OF_RB] <= offset + d_way + SAFETY_MARGIN:
                least = min(least, _segment_clearance(OBS, i, j, px, py, ux, uy, d, z_lo,
                                                      z_hi, r_mc))
        return least
    # a turn: the acceleration at phi from straight back (-u), towards the left for phi > 0
    ax = 0.0
    ay = 0.0
    if 2 <= way <= 5:
        phi = (0.25 * math.pi if way <= 3 else 0.5 * math.pi) * (1.0 if way % 2 == 0 else -1.0)
        c = math.cos(phi)
        s = math.sin(phi)
        ax = a_b * (-c * ux - s * uy)
        ay = a_b * (-c * uy + s * ux)
    stops_h = way <= 1
    stops_v = way != 1 and way != _WAY_HOLD
    # the slide: the closing speed on the nearest obstacle braked, the rest held
    closing = 0.0
    if way == _WAY_SLIDE:
        closing = max(0.0, -(vx * nx + vy * ny))
    tx = vx + closing * nx
    ty = vy + closing * ny
    sign_z = 1.0 if vz >= 0.0 else -1.0
    # the fastest anything moves relative to the vehicle on the way sets the step
    w = s_h + s_z + w_ob + (a_b * horizon if 2 <= way <= 5 else 0.0)
    n = min(MAX_SAMPLES, max(4, int(math.ceil(w * horizon / SAMPLE_STEP))))
    dt = horizon / n
    slack = 0.5 * w * dt
    for j in range(m):
        w_j = _speed_of(OBS, i, j)
        if OF[i, j, OF_D3] - OF[i, j, OF_RB] > offset + d_way + w_j * horizon + SAFETY_MARGIN:
            continue
        for k in range(n + 1):
            t = k * dt
            if way == _WAY_SLIDE:
                d = _travel(closing, t, STOP_DELAY, a_b, True)
                x = px + tx * t - nx * d
                y = py + ty * t - ny * d
            else:
                d = _travel(s_h, t, STOP_DELAY, a_b, stops_h)
                x = px + ux * d
                y = py + uy * d
            if 2 <= way <= 5:
                tau = max(0.0, t - STOP_DELAY)
                x += 0.5 * ax * tau * tau
                y += 0.5 * ay * tau * tau
            z = pz + sign_z * _travel(s_z, t, CLIMB_STOP_DELAY, CLIMB_STOP_DECEL, stops_v)
            least = min(least, _clearance(OBS, i, j, x, y, z, t, r_mc) - slack)
    return least


@jit
def _brake_after(OBS, OF, P, i, m, px, py, pz, vx, vy, vz, vz1, ux, uy, fx, fy):
    """Least clearance [m] of a full brake begun one guidance update from now, the
    vehicle at (px, py, pz) [m] and (vx, vy, vz) [m/s] holding the velocity set point
    (ux, uy) [m/s] with the feedforward (fx, fy) [m/s^2] until then (the velocity loop,
    within the tilt limit) and reaching the climb rate vz1 [m/s]."""
    dt_c = P[i, P_DT] * P[i, P_CTRL_EVERY]
    a_max = P[i, P_G] * P[i, P_TAN_TILT]
    ax = fx + P[i, P_KPV] * (ux - vx)
    ay = fy + P[i, P_KPV] * (uy - vy)
    a_h = math.sqrt(ax * ax + ay * ay)
    if a_h > a_max:
        ax *= a_max / a_h
        ay *= a_max / a_h
    offset = (math.sqrt(vx * vx + vy * vy) + abs(vz)) * dt_c
    return _way_clearance(OBS, OF, P, i, m, offset, px + vx * dt_c, py + vy * dt_c,
                          pz + vz * dt_c, vx + ax * dt_c, vy + ay * dt_c, vz1, 0, 0.0, 0.0)


@jit
def safety(X, CF, P, TGT, OBS, OF, i, t, m):
    """The safety layer on vehicle i's shaped set point at time t [s] (see the module):
    pass it, or override it with the way out that keeps the most clearance."""
    CF[i, CF_VZ_MIN] = -math.inf
    CF[i, CF_VZ_MAX] = math.inf
    if m == 0:
        return
    px = X[i, X_X]
    py = X[i, X_Y]
    pz = X[i, X_Z]
    vx = X[i, X_VX]
    vy = X[i, X_VY]
    vz = X[i, X_VZ]
    g = P[i, P_G]
    dt_c = P[i, P_DT] * P[i, P_CTRL_EVERY]
    ux = CF[i, CF_VSPX]
    uy = CF[i, CF_VSPY]
    fx = CF[i, CF_AFFX]
    fy = CF[i, CF_AFFY]
    # the climb rate one update on: the climb loop towards the altitude loop's rate, which
    # aims at the target's altitude within the vertical barrier
    vmc = P[i, P_MAXCLIMB]
    z_aim = min(CF[i, CF_ZCEIL], max(CF[i, CF_ZFLOOR], TGT[i, 2]))  # the vertical barrier's
    vz_sp = min(vmc, max(-vmc, P[i, P_KPALT] * (z_aim - pz)))
    vz1 = vz + min(0.5 * g, max(-0.5 * g, P[i, P_KPCLIMB] * (vz_sp - vz))) * dt_c
    # a quick look first: is any row within reach of a brake from one update on? (a
    # bound: the set point cannot change the speed by more than the tilt limit allows)
    s1 = math.sqrt(vx * vx + vy * vy) + g * P[i, P_TAN_TILT] * dt_c
    offset = (math.sqrt(vx * vx + vy * vy) + abs(vz)) * dt_c
    d_way, horizon = _way_reach(P, i, s1, abs(vz1), 0)
    c_now = math.inf
    nearest = -1
    near = False
    for j in range(m):
        c = OF[i, j, OF_D3] - OF[i, j, OF_RB]
        if c < c_now:
            c_now = c
            nearest = j
        if c <= offset + d_way + _speed_of(OBS, i, j) * (horizon + dt_c) + SAFETY_MARGIN:
            near = True
    if not near:
        return
    # the brake must keep SAFETY_MARGIN or, nearer already (the paper's law flies its
    # cone's edge within millimetres), KEEP_FRACTION of the clearance there is now (so
    # that sliding along the obstacle or leaving it always passes)
    keep = min(SAFETY_MARGIN, KEEP_FRACTION * c_now)
    if _brake_after(OBS, OF, P, i, m, px, py, pz, vx, vy, vz, vz1, ux, uy, fx, fy) >= keep:
        return
    CF[i, CF_SAFE_N] += 1.0
    if CF[i, CF_SAFE_T] < 0.0:
        CF[i, CF_SAFE_T] = t
    # the ways out, the least change first: the set point without what it has towards
    # the nearest obstacle, sliding along it (near it and slow, braking alone would stop
    # the vehicle where the law steers it round), if a brake after it still keeps clear
    nx = px - OBS[i, nearest, OB_X]
    ny = py - OBS[i, nearest, OB_Y]
    nn = math.sqrt(nx * nx + ny * ny)
    nx = nx / nn if nn > 1e-9 else 0.0
    ny = ny / nn if nn > 1e-9 else 0.0
    inward = min(0.0, ux * nx + uy * ny)
    sx = ux - inward * nx
    sy = uy - inward * ny
    inward_f = min(0.0, fx * nx + fy * ny)
    gx = fx - inward_f * nx
    gy = fy - inward_f * ny
    if _brake_after(OBS, OF, P, i, m, px, py, pz, vx, vy, vz, vz1, sx, sy, gx, gy) >= keep:
        # the slide turns the set point; the speed the shaping remembers (its rise limit
        # starts from it) stays the law's: else the next update's set point, risen from
        # the shorter slid one, would be slid shorter again, and a vehicle that needed
        # turning by a few degrees would be braked from 2 m/s to 0.3 in a tenth of a
        # second and held slow for two more by the rise limit
        CF[i, CF_VSPX] = sx
        CF[i, CF_VSPY] = sy
        CF[i, CF_AFFX] = gx
        CF[i, CF_AFFY] = gy
        return
    # else the way that keeps the most clearance, the slide where it keeps as much
    way = _WAY_SLIDE
    best = _way_clearance(OBS, OF, P, i, m, 0.0, px, py, pz, vx, vy, vz, _WAY_SLIDE, nx, ny)
    for k in range(_WAY_SLIDE):
        c = _way_clearance(OBS, OF, P, i, m, 0.0, px, py, pz, vx, vy, vz, k, nx, ny)
        if c > best + 1e-3:
            best = c
            way = k
    if way == _WAY_HOLD:
        return
    if way == _WAY_SLIDE:
        # the slide's set point, and the closing speed braked at full authority (the
        # velocity loop's share counted)
        closing = max(0.0, -(vx * nx + vy * ny))
        a_max = g * P[i, P_TAN_TILT]
        a = max(0.0, min(a_max, BRAKE_GAIN * closing) - P[i, P_KPV] * closing)
        CF[i, CF_VSPX] = sx
        CF[i, CF_VSPY] = sy
        CF[i, CF_AFFX] = gx + a * nx
        CF[i, CF_AFFY] = gy + a * ny
        CF[i, CF_SPEED_CMD] = math.sqrt(sx * sx + sy * sy)
        CF[i, CF_VZ_MIN] = 0.0
        CF[i, CF_VZ_MAX] = 0.0
    elif way <= 1:
        brake(CF, P, i, vx, vy, way == 0)
    else:
        s = math.sqrt(vx * vx + vy * vy)
        ex = vx / s if s > 1e-9 else 0.0
        ey = vy / s if s > 1e-9 else 0.0
        a_max = g * P[i, P_TAN_TILT]
        phi = (0.25 * math.pi if way <= 3 else 0.5 * math.pi) * (1.0 if way % 2 == 0 else -1.0)
        c = math.cos(phi)
        sn = math.sin(phi)
        CF[i, CF_VSPX] = vx
        CF[i, CF_VSPY] = vy
        CF[i, CF_AFFX] = a_max * (-c * ex - sn * ey)
        CF[i, CF_AFFY] = a_max * (-c * ey + sn * ex)
        CF[i, CF_SPEED_CMD] = s
        CF[i, CF_VZ_MIN] = 0.0
        CF[i, CF_VZ_MAX] = 0.0


@jit
def brake(CF, P, i, vx, vy, climb_too):
    """The full brake's set points for vehicle i flying at (vx, vy) [m/s]: velocity set
    point 0, the feedforward full authority back along the velocity (the velocity loop's
    own share counted), and, ``climb_too``, the climb rate held at 0."""
    s = math.sqrt(vx * vx + vy * vy)
    ux = vx / s if s > 1e-9 else 0.0
    uy = vy / s if s > 1e-9 else 0.0
    a_max = P[i, P_G] * P[i, P_TAN_TILT]
    a = max(0.0, min(a_max, BRAKE_GAIN * s) - P[i, P_KPV] * s)
    CF[i, CF_VSPX] = 0.0
    CF[i, CF_VSPY] = 0.0
    CF[i, CF_AFFX] = -a * ux
    CF[i, CF_AFFY] = -a * uy
    CF[i, CF_SPEED_CMD] = 0.0
    if climb_too:
        CF[i, CF_VZ_MIN] = 0.0
        CF[i, CF_VZ_MAX] = 0.0
