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

__all__ = ["wrap", "cone", "in_arc", "group_cones", "choose_side", "segment_blocked", "ray_hit"]

PI = math.pi
TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
# |alpha| below this is a tie (obstacle dead ahead) and counts as 0, so the
# left turn of SPEC 3.4 does not depend on the rounding of a rotated scene [rad]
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
    if dt > 1e-12:
        psi_mo = math.atan2(dy, dx)
    else:
        psi_mo = psi_m  # on the centre: alpha = 0, turn left (SPEC 3.4)
    alpha = wrap(psi_m - psi_mo)
    if abs(alpha) < ALPHA_TIE:
        alpha = 0.0
    if dt > boundary_radius:
        beta = math.asin(boundary_radius / dt)
    else:
        beta = HALF_PI
    return dt, psi_mo, alpha, beta


@jit
def in_arc(x, lo, hi):
    """True if the direction x [rad] lies strictly inside the arc (lo, hi) [rad],
    lo < hi, on the circle (any turn of 2 pi)."""
    d = turn(x - lo)
    return 0.0 < d < hi - lo


@jit
def group_cones(rel, half, active, order, group, lower, upper, left_member, right_member):
    """Merge overlapping cones into groups on the circle (eqs. 33-42).

    Cones are merged as arcs of directions: two that overlap across +/-180 deg
    are one group, as are any that overlap in a chain.

    Args:
        rel: (M,) bearing of each obstacle relative to the heading,
            rel = -alpha, in [rad]; positive is to the left.
        half: (M,) cone half-angle beta of each obstacle in [rad].
        active: (M,) nonzero for the obstacles that take part (detected).
        order, group: (M,) int scratch; ``group[j]`` gets the group index of
            obstacle j, or -1 when it takes no part.
        lower, upper: (M,) out: right and left edge of group g (relative to
            the heading) in [rad], lower[g] in [0, 2 pi) and
            lower[g] < upper[g] <= lower[g] + 2 pi; test directions against
            them with :func:`in_arc`. A group that closes the circle has
            upper - lower = 2 pi.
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
            # insertion sort by the right edge on the circle, so a wide cone joins its
            # neighbours; lower[k] holds the k-th right edge until the merge below
            # overwrites it (group g <= k is written after lower[k] is read)
            k = m
            key = turn(rel[j] - half[j])
            while k > 0 and lower[k - 1] > key:
                order[k] = order[k - 1]
                lower[k] = lower[k - 1]
                k -= 1
            order[k] = j
            lower[k] = key
            m += 1
    n_groups = 0
    for k in range(m):
        j = order[k]
        lo = lower[k]  # each cone as the arc [lo, lo + 2 beta], lo in [0, 2 pi)
        hi = lo + 2.0 * half[j]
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
    # across +/-180 deg: the last group runs on into the first ones (one turn up)
    while n_groups > 1 and upper[n_groups - 1] - TWO_PI >= lower[0]:
        last = n_groups - 1
        if upper[0] + TWO_PI > upper[last]:
            upper[last] = upper[0] + TWO_PI
            left_member[last] = left_member[0]
        for j in range(rel.shape[0]):
            if group[j] == 0:
                group[j] = last
        for g in range(n_groups - 1):
            lower[g] = lower[g + 1]
            upper[g] = upper[g + 1]
            left_member[g] = left_member[g + 1]
            right_member[g] = right_member[g + 1]
        for j in range(rel.shape[0]):
            if group[j] > 0:
                group[j] -= 1
        n_groups -= 1
    if n_groups > 0 and upper[n_groups - 1] - lower[n_groups - 1] > TWO_PI:
        upper[n_groups - 1] = lower[n_groups - 1] + TWO_PI  # closed around the vehicle
    if n_groups == 1 and upper[0] - TWO_PI >= lower[0]:
        upper[0] = lower[0] + TWO_PI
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
