"""The solvability oracle: reachability and shortest length against known geometry."""

from __future__ import annotations

import math

from conftest import SCENARIOS
from test_guidance import scenario, u_shape

from quadavoid_app.core.simulate import simulate
from quadavoid_app.oracle import local_minima, solvability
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
