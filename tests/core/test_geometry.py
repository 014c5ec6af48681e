"""Geometry of eqs. 4-10 and cone merging of eqs. 33-42, property-based."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from quadavoid_app.core import geometry
from quadavoid_app.core.guidance.laws import gain_law
from quadavoid_app.core.layout import SIDE_LEFT, SIDE_RIGHT

coord = st.floats(-1e3, 1e3, allow_nan=False)
angle = st.floats(-20.0, 20.0, allow_nan=False)
radius = st.floats(0.05, 50.0, allow_nan=False)

# compile (or load from numba's cache) before hypothesis times its first example
geometry.wrap(0.0)
geometry.cone(0.0, 0.0, 0.0, 1.0, 1.0, 0.5)
geometry.segment_blocked(0.0, 0.0, 1.0, 1.0, 2.0, 2.0, 0.5)
gain_law(0.1, 5.0, 0.2, 0.3, 0.4)


@given(st.floats(-1e6, 1e6, allow_nan=False))
def test_wrap_range_and_equivalence(a):
    w = geometry.wrap(a)
    assert -math.pi < w <= math.pi
    k = (a - w) / (2 * math.pi)
    assert abs(k - round(k)) < 1e-6


def test_wrap_edges():
    assert geometry.wrap(math.pi) == math.pi
    assert geometry.wrap(-math.pi) == math.pi
    assert geometry.wrap(0.0) == 0.0


@given(coord, coord, angle, coord, coord, radius)
def test_cone_is_finite_and_bounded(px, py, psi, ox, oy, r):
    dt, psi_mo, alpha, beta = geometry.cone(px, py, psi, ox, oy, r)
    for v in (dt, psi_mo, alpha, beta):
        assert math.isfinite(v)
    assert dt >= 0.0
    assert -math.pi < alpha <= math.pi
    assert 0.0 <= beta <= math.pi / 2
    if dt > r:
        # the tangent lines at psi_mo +/- beta touch the boundary circle: Dt sin(beta) = R
        assert math.isclose(dt * math.sin(beta), r, rel_tol=1e-9, abs_tol=1e-9)
    else:
        assert beta == math.pi / 2


@given(coord, coord, angle, coord, coord, radius)
@settings(max_examples=300)
def test_inside_cone_iff_ray_hits_sphere(px, py, psi, ox, oy, r):
    dt, psi_mo, alpha, beta = geometry.cone(px, py, psi, ox, oy, r)
    assume(dt > r * 1.001)
    assume(abs(abs(alpha) - beta) > 1e-6)
    far = 4.0 * dt
    hit = geometry.segment_blocked(px, py, px + far * math.cos(psi), py + far * math.sin(psi), ox, oy, r)
    assert hit == (abs(alpha) < beta)


def test_alpha_sign_convention():
    # heading north, obstacle to the north-east: the heading is left of the bearing, alpha > 0
    dt, psi_mo, alpha, beta = geometry.cone(0.0, 0.0, math.pi / 2, 1.0, 5.0, 1.0)
    assert alpha > 0
    # obstacle dead ahead: alpha = 0 (the paper turns left then)
    dt, psi_mo, alpha, beta = geometry.cone(0.0, 0.0, 0.0, 5.0, 0.0, 1.0)
    assert alpha == 0.0


def _rows(floats, ints):
    """The work rows of group_cones and choose_side: {row: values} into f and k."""
    m = len(next(iter(floats.values())))
    f = np.full((5, m), np.nan)
    k = np.full((6, m), -7, dtype=np.int64)
    for row, v in floats.items():
        f[row] = v
    for row, v in ints.items():
        k[row] = v
    return f, k, m


def _group(rel, half, active):
    f, k, m = _rows({geometry.CONE_REL: rel, geometry.CONE_HALF: half},
                    {geometry.CONE_ARMED: active})
    n = geometry.group_cones(f, k, m)
    return (n, k[geometry.CONE_GROUP], f[geometry.GROUP_LOWER, :n], f[geometry.GROUP_UPPER, :n],
            k[geometry.GROUP_LEFT, :n], k[geometry.GROUP_RIGHT, :n])


def _side(alpha, beta, group, g, left_member, right_member):
    f, k, m = _rows({geometry.CONE_ALPHA: alpha, geometry.CONE_HALF: beta},
                    {geometry.CONE_GROUP: group, geometry.GROUP_LEFT: left_member,
                     geometry.GROUP_RIGHT: right_member})
    return geometry.choose_side(f, k, m, g)


_group([0.0, 0.1], [0.1, 0.1], [1, 1])  # compile before hypothesis times an example
geometry.in_arc(0.0, -1.0, 1.0)
geometry.norm_above(0.0, 0.0, 1.0)
geometry.norm_below(0.0, 0.0, 1.0)
_side(np.zeros(1), np.full(1, 0.3), np.zeros(1, np.int64), 0, np.zeros(1, np.int64),
      np.zeros(1, np.int64))

cones = st.lists(st.tuples(st.floats(-3.0, 3.0), st.floats(0.0, 1.5), st.booleans()),
                 min_size=1, max_size=12)


TAU = 2 * math.pi


def _mod_close(a, b):
    d = (a - b) % TAU
    return min(d, TAU - d) < 1e-9


@given(cones)
@settings(max_examples=300)
def test_group_cones_partition_on_the_circle(items):
    rel = [c[0] for c in items]
    half = [c[1] for c in items]
    active = [int(c[2]) for c in items]
    n, group, lower, upper, lm, rm = _group(rel, half, active)
    assert n <= sum(active)
    for j, a in enumerate(active):
        if not a:
            assert group[j] == -1
            continue
        g = group[j]
        assert 0 <= g < n
        width = upper[g] - lower[g]
        assert 0.0 <= width <= TAU + 1e-12
        if width < TAU - 1e-9:
            # the member's arc lies within its group's arc, on the circle
            start = (rel[j] - half[j] - lower[g]) % TAU
            start = 0.0 if start > TAU - 1e-9 else start
            assert start + 2 * half[j] <= width + 1e-9
    for g in range(n):
        if upper[g] - lower[g] < TAU - 1e-9:
            # the edge members define the group's edges
            assert _mod_close(rel[lm[g]] + half[lm[g]], upper[g])
            assert _mod_close(rel[rm[g]] - half[rm[g]], lower[g])
        for h in range(n):
            if h != g:
                # groups do not overlap anywhere on the circle, +/-180 deg included; as
                # open arcs (in_arc is strict) two may share an edge, to rounding (a cone
                # of zero width on another's edge: found by hypothesis)
                assert (lower[h] - lower[g]) % TAU > upper[g] - lower[g] - 1e-12


def test_cones_overlapping_across_180_deg_are_one_group():
    # [108, 186] deg and [-179, -1] deg overlap between 181 and 186 deg
    rel = np.radians([147.0, -90.0])
    half = np.radians([39.0, 89.0])
    n, group, lower, upper, lm, rm = _group(rel, half, [1, 1])
    assert n == 1 and group[0] == group[1] == 0
    assert math.isclose(math.degrees(upper[0] - lower[0]), 359.0 - 108.0)
    assert geometry.in_arc(math.radians(189.0), lower[0], upper[0])
    assert not geometry.in_arc(0.0, lower[0], upper[0])


def test_cones_closing_the_circle_cover_every_direction():
    rel = np.radians([0.0, 90.0, 180.0, -90.0])
    n, group, lower, upper, lm, rm = _group(rel, np.radians([50.0] * 4), [1, 1, 1, 1])
    assert n == 1
    assert math.isclose(upper[0] - lower[0], TAU)


@given(angle, coord, coord, radius)
def test_alpha_tie_is_exactly_zero(psi, ox, oy, r):
    # an obstacle dead ahead, however the scene is rotated: alpha = 0, so left (docs/method.md, departure 4)
    d = math.hypot(ox, oy) + r + 1.0
    dt, psi_mo, alpha, beta = geometry.cone(0.0, 0.0, psi, d * math.cos(psi), d * math.sin(psi), r)
    assert alpha == 0.0


def test_paper_wall_merges():
    # three cones that overlap pairwise form one group; a far one stays alone
    n, group, lower, upper, lm, rm = _group([0.5, 0.0, -0.5, 2.5], [0.3, 0.3, 0.3, 0.2], [1, 1, 1, 1])
    assert n == 2
    assert group[0] == group[1] == group[2] != group[3]
    g = group[0]
    assert lm[g] == 0 and rm[g] == 2


@given(st.lists(st.floats(-1.4, 1.4), min_size=1, max_size=8))
def test_choose_side_rules(alphas):
    m = len(alphas)
    alpha = np.asarray(alphas)
    beta = np.full(m, 0.3)
    rel = -alpha
    n, group, lower, upper, lm, rm = _group(rel, beta, np.ones(m, np.int64))
    full_lm = np.zeros(m, np.int64)
    full_rm = np.zeros(m, np.int64)
    full_lm[:n] = lm
    full_rm[:n] = rm
    for g in range(n):
        members = alpha[group == g]
        side = _side(alpha, beta, group, g, full_lm, full_rm)
        if np.all(members >= 0):
            assert side == SIDE_LEFT
        elif np.all(members <= 0):
            assert side == SIDE_RIGHT
        else:
            jl, jr = full_lm[g], full_rm[g]
            e_left = beta[jl] - alpha[jl]
            e_right = -beta[jr] - alpha[jr]
            assert side == (SIDE_RIGHT if abs(e_left) > abs(e_right) else SIDE_LEFT)


@given(st.floats(-1.0, 1.0), st.floats(0.5, 10.0), st.floats(0.0, 1.5), st.floats(0.01, 2.0),
       st.floats(0.01, 2.0))
def test_gain_law_gives_negative_lyapunov_derivative(e, dt, beta, k1, k2):
    # eq. 22 with the law of eqs. 24-25: e' = sin(e) v / (Dt cos beta) - omega = -k2 e
    v, omega = gain_law(e, dt, beta, k1, k2)
    assume(math.cos(beta) > 1e-3)
    e_dot = math.sin(e) * v / (dt * math.cos(beta)) - omega
    assert math.isclose(e_dot, -k2 * e, rel_tol=1e-9, abs_tol=1e-12)
    assert e * e_dot <= 1e-15  # V' = -k2 e^2 <= 0


@given(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.floats(0.0, 5.0))
@settings(max_examples=500)
def test_norm_comparisons_are_hypots(x, y, r):
    # the squares decide only where they are sure; on the threshold hypot itself does
    assert geometry.norm_above(x, y, r) == (math.hypot(x, y) > r)
    assert geometry.norm_below(x, y, r) == (math.hypot(x, y) < r)


def test_norm_comparisons_at_the_threshold():
    for x, y in [(0.3, 0.0), (0.18, 0.24), (3.0, 4.0), (0.1, 0.1), (1e-170, 0.0)]:
        h = math.hypot(x, y)
        for r in (h, math.nextafter(h, 0.0), math.nextafter(h, 1.0), h * (1 + 1e-10), 0.0):
            assert geometry.norm_above(x, y, r) == (h > r)
            assert geometry.norm_below(x, y, r) == (h < r)
    assert not geometry.norm_above(math.nan, 0.0, 1.0) and not geometry.norm_below(math.nan, 0.0, 1.0)
