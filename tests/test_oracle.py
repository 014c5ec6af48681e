"""The solvability oracle: reachability and shortest length against known geometry."""

from __future__ import annotations

import math

from test_guidance import scenario, u_shape

from quadavoid_app.oracle import solvability


def test_open_plane_is_the_straight_line():
    found = solvability(scenario((0.0, 0.0), (12.0, 5.0), []))
    assert found.solvable
    assert math.isclose(found.shortest, 13.0, rel_tol=1e-9)


def test_one_sphere_is_tangents_and_an_arc():
    found = solvability(scenario((0.0, 0.0), (20.0, 0.0), [(10.0, 0.0, 2.0)]))
    R, d = 2.35, 10.0  # R_mc + R_ob, distance to the centre
    exact = 2 * math.sqrt(d * d - R * R) + R * (math.pi - 2 * math.acos(R / d))
    assert found.solvable
    assert exact <= found.shortest <= 1.005 * exact


def test_closed_ring_is_unsolvable():
    ring = [(10 + 3 * math.cos(a), 3 * math.sin(a), 1.0)
            for a in (2 * math.pi * k / 12 for k in range(12))]
    found = solvability(scenario((0.0, 0.0), (10.0, 0.0), ring))
    assert not found.solvable and found.shortest is None


def test_gap_narrower_than_the_corridor_is_closed():
    # two spheres whose boundary circles leave 0.2 m between them, T beyond a wall of them
    wall = [(10.0, y, 1.0) for y in (-1.45, 1.45)]
    gap_only = scenario((0.0, 0.0), (20.0, 0.0), wall)
    wide = solvability(gap_only, corridor=0.1)
    narrow = solvability(gap_only, corridor=0.3)
    assert wide.solvable and narrow.solvable  # around the ends either way ...
    assert wide.shortest == 20.0  # ... but only the thin corridor goes through
    assert narrow.shortest > 20.5


def test_u_shape_is_solvable_around_its_outside():
    start, target, obstacles = u_shape(8.0, 3.0, 5.0)
    found = solvability(scenario(start, target, obstacles))
    assert found.solvable
    assert found.shortest > found.straight + 3.0
