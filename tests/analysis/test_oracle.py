"""The solvability oracle: reachability and shortest length against known geometry."""

from __future__ import annotations

import math
from dataclasses import replace

from conftest import SCENARIOS
from core.test_guidance import scenario, u_shape
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from quadavoid_app.core.simulate import simulate
from quadavoid_app.oracle import local_minima, solvabilities, solvability, solvability_of_circles
from quadavoid_app.scenario_io import load_scenario, scenario_from_dict, scenario_to_dict


def test_open_plane_is_the_straight_line():
    found = solvability(scenario((0.0, 0.0), (12.0, 5.0), []))
    assert found.solvable
    assert math.isclose(found.shortest, 13.0, rel_tol=1e-9)


def test_one_sphere_is_tangents_and_an_arc():
    found = solvability(scenario((0.0, 0.0), (20.0, 0.0), [(10.0, 0.0, 2.0)]))
    R, d = 2.35, 10.0  # R_mc + R_ob, distance to the centre
    exact = 2 * math.sqrt(d * d - R * R) + R * (math.pi - 2 * math.acos(R / d))
    assert found.solvable
    assert math.isclose(found.shortest, exact, rel_tol=1e-12)
    assert math.isclose(found.turned, math.pi - 2 * math.acos(R / d), rel_tol=1e-12)


def one_circle(s, t, c, R):
    """The shortest way from s to t around one circle: the line where it is open, else
    the two tangents and the shorter arc between their points."""
    (sx, sy), (tx, ty), (cx, cy) = s, t, c
    ds, dt = math.hypot(sx - cx, sy - cy), math.hypot(tx - cx, ty - cy)
    gamma = abs(math.atan2(sy - cy, sx - cx) - math.atan2(ty - cy, tx - cx))
    gamma = min(gamma, 2 * math.pi - gamma)  # angle at the centre between s and t
    arc = gamma - math.acos(R / ds) - math.acos(R / dt)
    if arc <= 0.0:  # the line from s to t passes the circle
        return math.hypot(tx - sx, ty - sy), 0.0
    return math.sqrt(ds * ds - R * R) + math.sqrt(dt * dt - R * R) + R * arc, arc


coordinate = st.floats(-20.0, 20.0)


@settings(max_examples=200, deadline=None)
@given(coordinate, coordinate, coordinate, coordinate, coordinate, coordinate, st.floats(0.1, 5.0))
def test_around_one_circle_is_exact(sx, sy, tx, ty, cx, cy, R):
    assume(math.hypot(sx - cx, sy - cy) > 1.01 * R and math.hypot(tx - cx, ty - cy) > 1.01 * R)
    length, arc = one_circle((sx, sy), (tx, ty), (cx, cy), R)
    found = solvability_of_circles((sx, sy), (tx, ty), [(cx, cy, R)])
    assert found.solvable
    assert math.isclose(found.shortest, length, rel_tol=1e-9, abs_tol=1e-9)
    assert math.isclose(found.turned, arc, abs_tol=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.floats(2.0, 10.0), st.floats(0.5, 3.0), st.floats(0.0, 1.0), st.floats(2.0, 10.0))
def test_around_two_joined_circles_is_tangents_outer_tangent_and_arcs(a, R, overlap, after):
    # two equal circles on the line from s to t, closer than the corridor (or overlapping):
    # the way goes over both, along their common outer tangent y = R
    gap = 0.29 - overlap * 2.0 * R  # from 0.29 m apart to one on top of the other's centre
    b = a + 2.0 * R + gap  # the second centre
    L = b + R + after + 0.01
    assume(a > 1.01 * R and L - b > 1.01 * R)
    exact = (math.sqrt(a * a - R * R) + R * math.asin(R / a) + (b - a)
             + R * math.asin(R / (L - b)) + math.sqrt((L - b) ** 2 - R * R))
    found = solvability_of_circles((0.0, 0.0), (L, 0.0), [(a, 0.0, R), (b, 0.0, R)])
    assert found.solvable
    assert math.isclose(found.shortest, exact, rel_tol=1e-9)
    assert math.isclose(found.turned, math.asin(R / a) + math.asin(R / (L - b)), abs_tol=1e-9)


def test_two_circles_apart_by_the_corridor_or_more_let_the_line_through():
    wide = solvability_of_circles((0.0, 0.0), (20.0, 0.0), [(10.0, 1.16, 1.0), (10.0, -1.16, 1.0)])
    shut = solvability_of_circles((0.0, 0.0), (20.0, 0.0), [(10.0, 1.14, 1.0), (10.0, -1.14, 1.0)])
    assert wide.shortest == 20.0  # a 0.32 m gap
    # a 0.28 m gap is shut: round the pair, over the upper circle's far side
    R, c = 1.0, math.hypot(10.0, 1.14)
    exact = 2 * math.sqrt(c * c - R * R) + R * (2 * math.pi - 2 * math.atan2(10.0, 1.14)
                                                - 2 * math.acos(R / c))
    assert shut.solvable
    assert math.isclose(shut.shortest, exact, rel_tol=1e-12)


def test_many_fields_at_once_give_the_single_answers():
    import random

    rng = random.Random(7)
    fields = [((rng.uniform(-3, 0), rng.uniform(-3, 3)), (rng.uniform(20, 23), rng.uniform(-3, 3)),
               [(rng.uniform(3, 17), rng.uniform(-5, 5), rng.uniform(0.3, 2.5))
                for _ in range(rng.randint(0, 7))]) for _ in range(60)]
    ring = [(3 * math.cos(a), 3 * math.sin(a), 1.0) for a in (2 * math.pi * k / 10 for k in range(10))]
    fields[20:20] = [((-10.0, 0.0), (0.0, 0.0), ring), ((0.0, 0.0), (9.0, 0.0), ring)]
    together = solvabilities(fields, turned=True)
    alone = [solvability_of_circles(*f) for f in fields]
    assert together == alone
    assert {f.solvable for f in alone} == {True, False}  # both kinds among them


def test_a_start_inside_a_circle_or_a_target_closed_in_is_unsolvable():
    inside = solvability_of_circles((10.0, 0.5), (20.0, 0.0), [(10.0, 0.0, 1.0)])
    assert not inside.solvable and inside.shortest is None
    # T inside a ring of overlapping circles, the start outside: no way in
    ring = [(3 * math.cos(a), 3 * math.sin(a), 1.0) for a in (2 * math.pi * k / 10 for k in range(10))]
    closed_in = solvability_of_circles((-10.0, 0.0), (0.0, 0.0), ring)
    assert not closed_in.solvable
    # the same ring with one circle left out has a way in through the opening
    opened = solvability_of_circles((-10.0, 0.0), (0.0, 0.0), ring[1:])
    assert opened.solvable and opened.shortest > 10.0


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


def test_the_plane_cuts_spheres_cylinders_and_leaves_out_what_it_misses():
    from quadavoid_app.oracle import plane_circles
    from quadavoid_app.scenario_io import scenario_from_dict

    sc = scenario_from_dict({
        "name": "t",
        "start": {"position": [0.0, 0.0, 10.0]},
        "target": {"position": [20.0, 0.0, 10.0]},
        "obstacles": [
            {"id": "low", "position": [10.0, 0.0, 9.0], "radius": 2.0},  # centre 1 m below
            {"id": "high", "position": [10.0, 5.0, 20.0], "radius": 2.0},  # plane misses it
            {"id": "post", "shape": "cylinder", "position": [5.0, -4.0, 0.0], "radius": 1.0,
             "height": 30.0},
        ],
    })
    circles = sorted(plane_circles(sc))
    RB = 2.0 + sc.vehicle.radius
    assert len(circles) == 2
    (px, py, pr), (sx, sy, sr) = circles
    assert (px, py) == (5.0, -4.0) and math.isclose(pr, 1.0 + sc.vehicle.radius)
    assert (sx, sy) == (10.0, 0.0) and math.isclose(sr, math.sqrt(RB * RB - 1.0))
    assert solvability(sc).shortest > 20.0


def test_the_circles_of_many_scenarios_at_once_are_each_ones_own():
    from quadavoid_app.oracle import plane_circles, plane_circles_of

    base = load_scenario("paper-multi-18-24", SCENARIOS)
    raised = replace(base, start=(base.start[0], base.start[1], base.start[2] + 0.6))
    empty = replace(base, obstacles=())
    scs = [base, empty, raised, base]
    assert plane_circles_of(scs) == [plane_circles(sc) for sc in scs]
    assert plane_circles(raised) != plane_circles(base) and plane_circles(empty) == ()


def test_a_moving_obstacle_is_refused_by_name():
    import pytest

    from quadavoid_app.scenario_io import scenario_from_dict

    sc = scenario_from_dict({
        "name": "t",
        "start": {"position": [0.0, 0.0, 10.0]},
        "target": {"position": [20.0, 0.0, 10.0]},
        "obstacles": [{"id": "drifter", "position": [10.0, 0.0, 10.0], "radius": 1.0,
                       "velocity": [0.0, 0.5, 0.0]}],
    })
    with pytest.raises(ValueError, match="drifter"):
        solvability(sc)


def test_a_u_shape_stuck_run_is_a_true_local_minimum():
    start, target, obstacles = u_shape(12.0, 3.0, 1.0)
    stuck = scenario(start, target, obstacles, duration=600.0, escape="none")
    (found,) = local_minima([stuck])
    assert found is not None
    assert found.no_way_on and found.line_blocked and found.confirmed
    assert found.closest_after > found.distance - 3 * 0.5


def test_a_hasty_stuck_rule_ends_no_avoidance_that_travels_and_arrived_runs_have_none():
    # the paper's single obstacle with a 1 s stuck window and 2 m of progress asked for:
    # the rule of one window without progress, and revisiting, ended it stuck in the
    # middle of an avoidance that, flown on for 20 windows, arrived (the oracle found it
    # no local minimum); neither at rest nor in a cycle, it is not stuck, and arrives
    paper = load_scenario(str(SCENARIOS / "paper-single-left.json"))
    data = scenario_to_dict(paper)
    data["controller"].update(stuck_window=1.0, stuck_progress=2.0, stuck_radius=3.0,
                              escape="none")
    hasty = scenario_from_dict(data)
    found, arrived = local_minima([hasty, paper], windows=20.0)
    assert found is None and arrived is None
    assert simulate(hasty, log=False).outcome.value == "arrived"
