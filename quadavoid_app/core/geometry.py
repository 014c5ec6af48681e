"""Planar geometry of the guidance: angles, collision cones, merged groups.

Eqs. 4-16 (the cone of one obstacle) and 33-42 (cones merged into groups),
plus the blocked-segment test of the target approach. Pure functions on
numbers and small arrays, compiled by numba (:mod:`._compile`).

Conventions: headings counter-clockwise from +x in [rad], wrapped to
(-pi, pi]; obstacle geometry is planar (eq. 13 uses x and y only).
"""

from __future__ import annotations

import math

from ._compile import jit
from .layout import SIDE_LEFT, SIDE_RIGHT

__all__ = ["wrap", "cone", "cone_at", "in_arc", "group_cones", "choose_side", "segment_blocked", "ray_hit",
           "norm_above", "norm_below"]

PI = math.pi
TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
# |alpha| below this is a tie (obstacle dead ahead) and counts as 0, so the
# left turn of docs/method.md's departure 4 does not depend on the rounding of a rotated scene [rad]
ALPHA_TIE = 1e-9


@jit
def turn(a):
    """``a % TWO_PI`` with Python's semantics, bit for bit, in [rad]; for |a| < 4 pi
    without the division (fmod costs tens of cycles, and the guidance takes
    several per obstacle and update). Each branch is exact where Python's is:
    a -/+ 2 pi for |a| in [2 pi, 4 pi) by Sterbenz's lemma, and the one rounded
    addition for a negative a is the one Python makes."""
    if 0.0 <= a < TWO_PI:
        return a
    if TWO_PI <= a < 2.0 * TWO_PI:
        return a - TWO_PI
    if -TWO_PI <= a < 0.0:
        return a + TWO_PI
    if -2.0 * TWO_PI <= a < -TWO_PI:
        return (a + TWO_PI) + TWO_PI
    return a % TWO_PI


@jit
def wrap(a):
    """Angle ``a`` wrapped to (-pi, pi] in [rad]."""
    r = turn(a + PI)  # Python semantics: r in [0, 2 pi)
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
        psi_mo (wrapped, exactly 0 within ALPHA_TIE), and the half-angle beta = asin(R/Dt) of eq. 12, which
        is pi/2 when the vehicle is on or inside the boundary sphere.
    """
    dx = ox - px
    dy = oy - py
    dt = math.hypot(dx, dy)
    psi_mo, alpha, beta = cone_at(dx, dy, dt, psi_m, boundary_radius)
    return dt, psi_mo, alpha, beta


@jit
def cone_at(dx, dy, dt, psi_m, boundary_radius):
    """:func:`cone` of an obstacle centre (dx, dy) [m] from the vehicle whose distance
    dt = hypot(dx, dy) [m] the caller has already: returns (psi_mo, alpha, beta) [rad]."""
    if dt > 1e-12:
        psi_mo = math.atan2(dy, dx)
    else:
        psi_mo = psi_m  # on the centre: alpha = 0, turn left (docs/method.md, departure 4)
    alpha = wrap(psi_m - psi_mo)
    if abs(alpha) < ALPHA_TIE:
        alpha = 0.0
    if dt > boundary_radius:
        beta = math.asin(boundary_radius / dt)
    else:
        beta = HALF_PI
    return psi_mo, alpha, beta


# Relative margin beyond which the squares decide a comparison of a norm: far above the
# rounding of x^2 + y^2 and of hypot (a few units in the last place, 1e-15)
NORM_MARGIN = 1e-9


@jit
def norm_above(x, y, r):
    """``math.hypot(x, y) > r`` (r >= 0), the same answer, from the squares where they
    decide it: hypot costs tens of cycles, and where only the comparison is needed
    it is taken only within a relative NORM_MARGIN of the threshold."""
    s2 = x * x + y * y
    r2 = r * r
    if s2 > r2 * (1.0 + NORM_MARGIN):
        return True
    if s2 < r2 * (1.0 - NORM_MARGIN):
        return False
    return math.hypot(x, y) > r


@jit
def norm_below(x, y, r):
    """``math.hypot(x, y) < r`` (r >= 0), from the squares where they decide it (see
    :func:`norm_above`)."""
    s2 = x * x + y * y
    r2 = r * r
    if s2 < r2 * (1.0 - NORM_MARGIN):
        return True
    if s2 > r2 * (1.0 + NORM_MARGIN):
        return False
    return math.hypot(x, y) < r


@jit
def in_arc(x, lo, hi):
    """True if the direction x [rad] lies strictly inside the arc (lo, hi) [rad],
    lo < hi, on the circle (any turn of 2 pi)."""
    d = turn(x - lo)
    return 0.0 < d < hi - lo


# The work rows group_cones and choose_side read and write, one entry per obstacle j or
# group g: float rows of ``f`` ...
CONE_REL = 0
"""Per obstacle: bearing relative to the heading, rel = -alpha [rad] (positive: left)."""
CONE_HALF = 1
"""Per obstacle: cone half-angle beta [rad]."""
GROUP_LOWER = 2
"""Per group: right edge of the merged cone, relative to the heading [rad]."""
GROUP_UPPER = 3
"""Per group: left edge [rad]."""
CONE_ALPHA = 4
"""Per obstacle: collision-detection angle alpha [rad]."""
# ... and int rows of ``k``
CONE_ORDER = 1
"""Scratch: the sort order."""
CONE_GROUP = 2
"""Per obstacle: its group, -1 for none."""
GROUP_LEFT = 3
"""Per group: the member whose left edge is the group's (N_1)."""
GROUP_RIGHT = 4
"""Per group: the member whose right edge is the group's (P_n)."""
CONE_ARMED = 5
"""Per obstacle: nonzero for the obstacles that take part."""


@jit
def group_cones(f, k, m):
    """Merge overlapping cones into groups on the circle (eqs. 33-42).

    Cones are merged as arcs of directions: two that overlap across +/-180 deg
    are one group, as are any that overlap in a chain. The cones are those of
    obstacles 0 .. m-1 in the work rows (float ``f``, int ``k``, at least m
    columns; read and written in place, no view taken): CONE_REL, CONE_HALF and
    CONE_ARMED in; CONE_GROUP out, the group index of each obstacle or -1 when
    it takes no part; per group GROUP_LOWER, GROUP_UPPER, its right and left
    edge (relative to the heading) in [rad], lower in [0, 2 pi) and lower <
    upper <= lower + 2 pi (test directions against them with :func:`in_arc`; a
    group that closes the circle has upper - lower = 2 pi), and GROUP_LEFT,
    GROUP_RIGHT, its edge members (N_1 and P_n). CONE_ORDER is scratch.

    Returns:
        The number of groups.
    """
    n = 0
    for j in range(m):
        k[CONE_GROUP, j] = -1
        if k[CONE_ARMED, j] != 0:
            # insertion sort by the right edge on the circle, so a wide cone joins its
            # neighbours; lower[q] holds the q-th right edge until the merge below
            # overwrites it (group g <= q is written after lower[q] is read)
            q = n
            key = turn(f[CONE_REL, j] - f[CONE_HALF, j])
            while q > 0 and f[GROUP_LOWER, q - 1] > key:
                k[CONE_ORDER, q] = k[CONE_ORDER, q - 1]
                f[GROUP_LOWER, q] = f[GROUP_LOWER, q - 1]
                q -= 1
            k[CONE_ORDER, q] = j
            f[GROUP_LOWER, q] = key
            n += 1
    n_groups = 0
    for q in range(n):
        j = k[CONE_ORDER, q]
        lo = f[GROUP_LOWER, q]  # each cone as the arc [lo, lo + 2 beta], lo in [0, 2 pi)
        hi = lo + 2.0 * f[CONE_HALF, j]
        if n_groups > 0 and lo <= f[GROUP_UPPER, n_groups - 1]:
            g = n_groups - 1
            if hi > f[GROUP_UPPER, g]:
                f[GROUP_UPPER, g] = hi
                k[GROUP_LEFT, g] = j
        else:
            g = n_groups
            n_groups += 1
            f[GROUP_LOWER, g] = lo
            f[GROUP_UPPER, g] = hi
            k[GROUP_LEFT, g] = j
            k[GROUP_RIGHT, g] = j
        k[CONE_GROUP, j] = g
    # across +/-180 deg: the last group runs on into the first ones (one turn up)
    while n_groups > 1 and f[GROUP_UPPER, n_groups - 1] - TWO_PI >= f[GROUP_LOWER, 0]:
        last = n_groups - 1
        if f[GROUP_UPPER, 0] + TWO_PI > f[GROUP_UPPER, last]:
            f[GROUP_UPPER, last] = f[GROUP_UPPER, 0] + TWO_PI
            k[GROUP_LEFT, last] = k[GROUP_LEFT, 0]
        for j in range(m):
            if k[CONE_GROUP, j] == 0:
                k[CONE_GROUP, j] = last
        for g in range(n_groups - 1):
            f[GROUP_LOWER, g] = f[GROUP_LOWER, g + 1]
            f[GROUP_UPPER, g] = f[GROUP_UPPER, g + 1]
            k[GROUP_LEFT, g] = k[GROUP_LEFT, g + 1]
            k[GROUP_RIGHT, g] = k[GROUP_RIGHT, g + 1]
        for j in range(m):
            if k[CONE_GROUP, j] > 0:
                k[CONE_GROUP, j] -= 1
        n_groups -= 1
    if n_groups > 0 and f[GROUP_UPPER, n_groups - 1] - f[GROUP_LOWER, n_groups - 1] > TWO_PI:
        # closed around the vehicle
        f[GROUP_UPPER, n_groups - 1] = f[GROUP_LOWER, n_groups - 1] + TWO_PI
    if n_groups == 1 and f[GROUP_UPPER, 0] - TWO_PI >= f[GROUP_LOWER, 0]:
        f[GROUP_UPPER, 0] = f[GROUP_LOWER, 0] + TWO_PI
    return n_groups


@jit
def choose_side(f, k, m, g):
    """Turn direction for group g of :func:`group_cones`: +1 left, -1 right (the paper's eqs. 33-42,
    several obstacles), from CONE_ALPHA and CONE_HALF of obstacles 0 .. m-1.

    All members' alpha >= 0: left; all <= 0: right; mixed: compare the errors
    to the group's left edge (member N_1) and right edge (member P_n).
    """
    all_pos = True
    all_neg = True
    for j in range(m):
        if k[CONE_GROUP, j] == g:
            if f[CONE_ALPHA, j] < 0.0:
                all_pos = False
            if f[CONE_ALPHA, j] > 0.0:
                all_neg = False
    if all_pos:
        return SIDE_LEFT
    if all_neg:
        return SIDE_RIGHT
    jl = k[GROUP_LEFT, g]
    jr = k[GROUP_RIGHT, g]
    e_left = f[CONE_HALF, jl] - f[CONE_ALPHA, jl]
    e_right = -f[CONE_HALF, jr] - f[CONE_ALPHA, jr]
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
def ray_hit(dt, alpha, boundary_radius):
    """Distance [m] along a ray at collision-detection angle alpha [rad] to the
    boundary circle of radius R [m] whose centre is Dt [m] away; inf when the
    ray misses it, 0 from on or inside it."""
    if dt <= boundary_radius:
        return 0.0
    ca = math.cos(alpha)
    if ca <= 0.0:
        return math.inf
    d_perp2 = dt * dt - (dt * ca) ** 2
    r2 = boundary_radius * boundary_radius
    if d_perp2 >= r2:
        return math.inf
    return dt * ca - math.sqrt(r2 - d_perp2)
