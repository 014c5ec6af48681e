"""Runs as wholes: invariance, mirror symmetry, degenerate geometry, finite numbers."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import SCENARIOS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadavoid_app.core import Fleet, Obstacle, Scenario, SimParams, simulate, validate
from quadavoid_app.core import layout as L
from quadavoid_app.scenario_io import load_scenario


def paper(name):
    return load_scenario(str(SCENARIOS / f"{name}.json"))


def transform(sc, angle, shift, mirror=False):
    """Rotate the whole scenario by ``angle`` about the origin, then shift it; mirror y first."""
    c, s = math.cos(angle), math.sin(angle)

    def f(p):
        x, y, z = p
        if mirror:
            y = -y
        return (c * x - s * y + shift[0], s * x + c * y + shift[1], z)

    return replace(sc, start=f(sc.start), target=f(sc.target),
                   obstacles=tuple(Obstacle(o.id, f(o.position), o.radius) for o in sc.obstacles))


def signature(result):
    return [(e.type, e.obstacle, e.side) for e in result.events]


@pytest.mark.parametrize("name", ["paper-single-left", "paper-multi-20-22"])
@pytest.mark.parametrize("angle, shift", [(0.7, (30.0, -12.0)), (2.9, (-100.0, 40.0)), (-2.0, (0.0, 0.0))])
def test_rotation_and_translation_keep_event_times(name, angle, shift):
    base = simulate(paper(name))
    moved = simulate(transform(paper(name), angle, shift))
    assert signature(moved) == signature(base)
    for a, b in zip(base.events, moved.events, strict=True):
        assert abs(a.t - b.t) <= 0.02
    assert moved.outcome == base.outcome
    assert abs(moved.min_clearance - base.min_clearance) < 2e-3


@pytest.mark.parametrize("name", ["paper-single-left", "paper-single-right", "paper-multi-18-24"])
def test_mirror_swaps_the_side(name):
    base = simulate(paper(name))
    mirrored = simulate(transform(paper(name), 0.3, (5.0, 5.0), mirror=True))
    swap = {"left": "right", "right": "left", None: None}
    assert [(t, o, swap[s]) for t, o, s in signature(base)] == signature(mirrored)
    for a, b in zip(base.events, mirrored.events, strict=True):
        assert abs(a.t - b.t) <= 0.02


def test_obstacle_exactly_on_the_line_turns_left():
    sc = validate(Scenario("on-line", (0, 0, 10), (30, 0, 10), (Obstacle("O1", (15, 0, 10), 2.0),)))
    r = simulate(sc)
    act = next(e for e in r.events if e.type == "activate")
    assert act.side == "left"
    assert r.outcome.value == "arrived"
    assert r.min_clearance >= -0.01


def test_start_at_rest_flies_and_arrives():
    sc = validate(Scenario("rest", (1, 1, 10), (11, 23, 10), (Obstacle("O1", (8, 15, 10), 2.0),),
                           start_speed=0.0))
    r = simulate(sc)
    assert r.outcome.value == "arrived"


def test_no_obstacles_straight_to_target():
    sc = validate(Scenario("empty", (0, 0, 10), (10, 0, 10), ()))
    r = simulate(sc)
    assert r.outcome.value == "arrived"
    assert math.isinf(r.min_clearance)
    assert abs(r.path_length - 10.0) < 0.3


def test_timeout_when_duration_too_short():
    sc = validate(Scenario("short", (0, 0, 10), (100, 0, 10), (), sim=SimParams(duration=3.0)))
    r = simulate(sc)
    assert r.outcome.value == "timeout"
    assert abs(r.end_time - 3.0) < 1e-9


def test_target_boxed_in_is_reported_stuck_not_hung():
    # a ring of overlapping spheres around the target: no way in
    ring = tuple(Obstacle(f"O{k}", (20 + 4.0 * math.cos(a), 4.0 * math.sin(a), 10), 2.2)
                 for k, a in enumerate(np.linspace(0, 2 * math.pi, 9)[:-1]))
    sc = validate(Scenario("boxed", (0, 0, 10), (20, 0, 10), ring, sim=SimParams(duration=900.0)))
    r = simulate(sc)
    assert r.outcome.value in ("stuck", "timeout")
    assert r.outcome.value == "stuck"
    assert r.min_clearance >= -0.01
    assert r.end_time < 900.0


def test_collision_reported_when_an_obstacle_lands_on_the_vehicle():
    sc = paper("paper-single-left")
    fleet = Fleet([sc], halt=False)
    fleet.advance(2000)
    x, y = fleet.X[0, L.X_X], fleet.X[0, L.X_Y]
    fleet.set_obstacles(0, replace(sc, obstacles=(Obstacle("O1", (x, y, 10.0), 2.0),)))  # Dt = 0
    fleet.advance(500)
    events = [e.type for e in fleet.events(0)]
    assert "collision" in events
    assert fleet.outcome(0).value == "collided"
    assert np.all(np.isfinite(fleet.X)) and np.all(np.isfinite(fleet.CF[0, :L.CF_ALPHA]))


finite = st.floats(-40.0, 40.0, allow_nan=False)


@st.composite
def random_scenarios(draw):
    start = (draw(finite), draw(finite), 10.0)
    target = (draw(finite), draw(finite), draw(st.floats(5.0, 15.0)))
    obstacles = []
    for k in range(draw(st.integers(0, 6))):
        obstacles.append(Obstacle(f"O{k}", (draw(finite), draw(finite), 10.0), draw(st.floats(0.1, 3.0))))
    return Scenario("random", start, target, tuple(obstacles), start_speed=draw(st.floats(0.0, 4.0)),
                    start_heading=draw(st.none() | st.floats(-10.0, 10.0)), sim=SimParams(duration=15.0))


@given(st.lists(random_scenarios(), min_size=1, max_size=6))
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_any_finite_input_gives_finite_numbers(scenarios):
    # no validation here on purpose: starts inside spheres and targets on obstacles included
    fleet = Fleet(scenarios, halt=True)
    fleet.run()
    assert np.all(np.isfinite(fleet.X))
    for i in range(len(scenarios)):
        assert fleet.outcome(i) is not None
        traj = fleet.trajectory(i)
        for name in ("x", "y", "z", "speed", "yaw_rate", "roll", "pitch"):
            assert np.all(np.isfinite(traj.raw(name)))
        for ev in fleet.events(i):
            assert math.isfinite(ev.t)


@pytest.mark.parametrize("k1, k2", [(0.4, 0.3), (0.3, 0.2), (0.5, 0.2)])
def test_barrier_keeps_low_k2_out_of_the_sphere(k1, k2):
    base = paper("paper-multi-18-24")
    sc = replace(base, controller=replace(base.controller, k1=k1, k2=k2))
    r = simulate(sc)
    assert r.min_clearance >= 0.0
    assert r.outcome.value != "collided"
    # without the barrier (and without the safety layer, which would stop it short) the
    # lagging 6-DOF vehicle grazes the sphere here
    loose = replace(sc, controller=replace(sc.controller, barrier_rate=1e9, safety="off"))
    assert simulate(loose).outcome.value == "collided"
