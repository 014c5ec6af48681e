"""Obstacles in 3D: the section by the flight plane, 3D range and clearance, targets above."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadavoid_app.core import Obstacle, Scenario, simulate, validate
from quadavoid_app.core import layout as L
from quadavoid_app.core.sections import clearance, pack_rows, section
from quadavoid_app.errors import InvalidInput

R_MC = 0.35


def _one_row(ob: Obstacle) -> np.ndarray:
    obs = np.zeros((1, 1, L.N_OB))
    pack_rows(ob.rows(), obs[0])
    return obs


def test_sphere_section_radius_and_3d_range():
    obs = _one_row(Obstacle("O1", (0.0, 0.0, 10.0), 2.0))
    R = 2.0 + R_MC
    rs, d3, rb = section(obs, 0, 0, 5.0, 11.0, R_MC)
    assert rs == pytest.approx(math.sqrt(R * R - 1.0))
    assert d3 == pytest.approx(math.hypot(5.0, 1.0))
    assert rb == R
    rs, d3, _ = section(obs, 0, 0, 0.0, 10.0 + R + 1e-9, R_MC)
    assert rs == 0.0 and d3 == pytest.approx(R)  # just above its top: no section
    rs, _, _ = section(obs, 0, 0, 5.0, 10.0, R_MC)
    assert rs == R  # in the plane: the paper's boundary circle


def test_cylinder_section_band():
    obs = _one_row(Obstacle("T", (0.0, 0.0, 2.0), 1.0, shape="cylinder", height=6.0))
    R = 1.0 + R_MC
    for z in (2.0 - R_MC + 1e-6, 5.0, 8.0 + R_MC - 1e-6):
        assert section(obs, 0, 0, 4.0, z, R_MC)[0] == R
    for z in (2.0 - R_MC - 1e-6, 8.0 + R_MC + 1e-6, 30.0):
        assert section(obs, 0, 0, 4.0, z, R_MC)[0] == 0.0
    # above the top, straight over the axis: clearance is the height above it minus R_mc
    _, d3, rb = section(obs, 0, 0, 0.0, 11.0, R_MC)
    assert d3 - rb == pytest.approx(3.0 - R_MC)
    # beside it within the band: the planar gap
    _, d3, rb = section(obs, 0, 0, 4.0, 5.0, R_MC)
    assert d3 - rb == pytest.approx(3.0 - R_MC)


@settings(max_examples=200, deadline=None)
@given(dt=st.floats(0.0, 20.0), dz=st.floats(-10.0, 10.0), r=st.floats(0.1, 3.0))
def test_sphere_clearance_is_the_3d_gap(dt, dz, r):
    obs = _one_row(Obstacle("O1", (0.0, 0.0, 0.0), r))
    rs, d3, rb = section(obs, 0, 0, dt, dz, R_MC)
    if abs(dz) >= 0.01:  # outside the altitude dead band the geometry is exact
        assert d3 - rb == pytest.approx(math.hypot(dt, dz) - r - R_MC, abs=1e-12)
    assert 0.0 <= rs <= rb
    # a section exists exactly where the plane cuts the boundary sphere
    assert (rs > 0.0) == (abs(dz) < rb)


def _straight(z_obstacle: float, y_obstacle: float = 0.0) -> Scenario:
    return Scenario("s", (0.0, 0.0, 10.0), (24.0, 0.0, 10.0),
                    (Obstacle("O1", (12.0, y_obstacle, z_obstacle), 2.0),))


def test_sphere_far_above_the_plane_is_no_obstacle():
    r = simulate(_straight(10.0 + 2.0 + R_MC + 0.2))
    assert [e.type for e in r.events] == ["arrive"]
    assert np.max(np.abs(r.trajectory.raw("y"))) < 0.01
    assert r.min_clearance > 0.0


def test_sphere_cut_one_metre_off_centre_is_avoided_with_its_section():
    R = 2.0 + R_MC
    r = simulate(_straight(11.0, 0.3))
    types = [e.type for e in r.events]
    assert r.outcome.value == "arrived"
    assert "detect" in types and "activate" in types
    assert r.min_clearance >= 0.0
    x, y = r.trajectory.raw("x"), r.trajectory.raw("y")
    closest = float(np.min(np.hypot(x - 12.0, y - 0.3)))
    rs = math.sqrt(R * R - 1.0)
    # it skirted the section (radius 2.13 m), closer than the full boundary (2.35 m) allows
    assert rs - 0.02 <= closest < R - 0.1


def test_target_twenty_metres_above_an_obstacle_is_accepted_and_reached():
    sc = Scenario("up", (0.0, 0.0, 2.0), (12.0, 12.0, 22.0),
                  (Obstacle("O1", (12.0, 12.0, 2.0), 2.0),))
    validate(sc)
    r = simulate(sc)
    assert r.outcome.value == "arrived"
    assert r.min_clearance > 0.0
    end = r.trajectory.samples[-1]
    assert abs(end[L.LG_Z] - 22.0) < 0.1 and math.hypot(end[L.LG_X] - 12, end[L.LG_Y] - 12) < 0.1


def test_start_and_target_are_checked_in_3d():
    ob = Obstacle("O1", (12.0, 12.0, 2.0), 2.0)
    with pytest.raises(InvalidInput, match="target.position"):
        validate(Scenario("in", (0.0, 0.0, 2.0), (12.0, 12.5, 3.0), (ob,)))
    with pytest.raises(InvalidInput, match="start.position"):
        validate(Scenario("in", (12.0, 12.0, 0.5), (0.0, 0.0, 2.0), (ob,)))
    validate(Scenario("above", (12.0, 12.0, 5.0), (0.0, 0.0, 2.0), (ob,)))  # 3 m above: outside
    assert clearance(ob.rows(), (12.0, 12.0, 5.0), R_MC) == pytest.approx(3.0 - 2.0 - R_MC)


def test_cylinder_fields_are_checked():
    base = dict(id="T", position=(5.0, 5.0, 0.0), radius=1.0, shape="cylinder")
    with pytest.raises(InvalidInput, match=r"obstacles\[0\].height"):
        validate(Scenario("c", (0.0, 0.0, 2.0), (10.0, 0.0, 2.0), (Obstacle(**base, height=0.0),)))
    with pytest.raises(InvalidInput, match=r"obstacles\[0\].shape"):
        validate(Scenario("c", (0.0, 0.0, 2.0), (10.0, 0.0, 2.0),
                          (Obstacle("T", (5.0, 5.0, 0.0), 1.0, shape="cone"),)))


def test_over_a_low_cylinder_and_around_a_tall_one():
    low = Obstacle("low", (10.0, 0.2, 0.0), 1.5, shape="cylinder", height=2.0)
    tall = Obstacle("tall", (10.0, 0.2, 0.0), 1.5, shape="cylinder", height=20.0)
    start, target = (0.0, 0.0, 6.0), (20.0, 0.0, 6.0)
    over = simulate(Scenario("over", start, target, (low,)))
    around = simulate(Scenario("around", start, target, (tall,)))
    assert over.outcome.value == around.outcome.value == "arrived"
    assert [e.type for e in over.events] == ["arrive"]
    assert "activate" in [e.type for e in around.events]
    x, y = around.trajectory.raw("x"), around.trajectory.raw("y")
    assert np.min(np.hypot(x - 10.0, y - 0.2)) > 1.5 + R_MC - 0.01  # round its full section
    assert around.min_clearance >= 0.0
