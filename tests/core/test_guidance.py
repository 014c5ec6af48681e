"""The guidance's behaviour in the cases that broke it: each test reproduces one defect.

Scenarios are built in code (plain dicts, as a scenario file would hold them) so
each test shows the geometry it is about.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import SCENARIOS

from quadavoid_app.core import Fleet, simulate
from quadavoid_app.core import layout as L
from quadavoid_app.core.gains import gain_bounds
from quadavoid_app.core.simulate import Outcome
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import load_scenario, scenario_from_dict, scenario_to_dict


def scenario(start, target, obstacles, duration=60.0, **controller):
    data = {
        "name": "t",
        "start": {"position": [start[0], start[1], 10.0]},
        "target": {"position": [target[0], target[1], 10.0]},
        "obstacles": [{"id": f"O{k}", "position": [x, y, 10.0], "radius": r}
                      for k, (x, y, r) in enumerate(obstacles)],
        "sim": {"duration": duration},
    }
    if controller:
        data["controller"] = controller
    return scenario_from_dict(data)


def events(result, kind):
    return [e for e in result.events if e.type == kind]


def u_shape(depth, half, start_x, step=1.5, radius=1.0, bottom_x=12.0):
    """Overlapping spheres in a U open towards -x, the vehicle inside, T behind the bottom."""
    obstacles = [(bottom_x, float(y), radius) for y in np.arange(-half, half + 1e-9, step)]
    for x in np.arange(bottom_x - depth, bottom_x, step):
        obstacles += [(float(x), -half, radius), (float(x), half, radius)]
    return (start_x, 0.0), (20.0, 0.0), obstacles


# --- 1 and 5: a target in front of an obstacle ------------------------------------------


def test_target_in_front_of_an_obstacle_is_reached_without_avoiding():
    # T at 20 m, the sphere behind it (boundary from 13.65 to 18.35 m): the straight
    # flight stops at T before it gets near the sphere, so nothing is to be avoided
    r = simulate(scenario((40.0, 0.0), (20.0, 0.0), [(16.0, 0.0, 2.0)], duration=120.0))
    assert r.outcome.value == "arrived"
    assert not events(r, "activate")
    assert r.path_length < 1.1 * 20.0


@pytest.mark.parametrize("speed, turn_deg", [(0.6, 176.0), (1.0, 179.0), (1.5, 172.0),
                                             (2.0, 176.0)])
def test_approach_next_to_a_sphere_does_not_dip_into_it(speed, turn_deg):
    # Where the paper's law completes an avoidance the vehicle sits a millimetre off
    # the boundary; if the line to T is clear there (here: T behind, nearly reversing
    # the course), the approach takes over. Its set point must not carry it in.
    R = 2.35
    a = math.radians(turn_deg)
    sc = scenario((0.0, R + 0.001), (6.0 * math.cos(a), R + 0.001 + 6.0 * math.sin(a)),
                  [(0.0, 0.0, 2.0)], duration=20.0)
    fleet = Fleet([sc], halt=True, log=False)
    fleet.X[0, L.X_VX] = speed  # moving along the tangent, facing it
    fleet.X[0, L.X_VY] = 0.0
    fleet.X[0, L.X_PSI] = 0.0
    fleet.CF[0, L.CF_PSI_CMD] = 0.0
    fleet.CF[0, L.CF_VSPX] = speed
    fleet.CF[0, L.CF_SPEED_CMD] = speed
    fleet.CI[0, L.CI_MODE] = L.MODE_APPROACH
    fleet.CI[0, L.CI_COMPLETED] = 1
    fleet.OI[0, 0, L.OI_DETECTED] = 1
    fleet.advance(8000)
    assert fleet.outcome(0) != Outcome.COLLIDED
    assert fleet.CF[0, L.CF_MIN_CLEAR] > 0.0


# --- 2: merged cones across +/-180 deg ---------------------------------------------------


@pytest.mark.parametrize("depth, half, start_x", [(8.0, 3.0, 5.0), (8.0, 4.0, 8.0),
                                                  (12.0, 3.0, 6.0), (16.0, 6.0, -3.0)])
def test_closed_u_shape_never_collides(depth, half, start_x):
    start, target, obstacles = u_shape(depth, half, start_x)
    r = simulate(scenario(start, target, obstacles, duration=600.0, escape="none"))
    assert r.outcome.value in ("stuck", "arrived"), [e.to_dict() for e in r.events][-4:]
    assert r.min_clearance > 0.0


# --- 4: stuck only without progress ------------------------------------------------------


def test_long_detour_along_a_wall_is_not_stuck():
    # a wall of 9 touching spheres across the line: the detour around its end takes
    # longer than the stuck window without getting any closer to T
    wall = [(10.0, -8.0 + 2.0 * k, 1.0) for k in range(9)]
    r = simulate(scenario((0.0, 0.0), (20.0, 0.0), wall, duration=120.0, escape="none"))
    assert r.outcome.value == "arrived"


@pytest.mark.parametrize("name", ["paper-multi-18-24", "paper-multi-20-22"])
def test_slow_heading_gain_detour_is_not_stuck(name):
    data = scenario_to_dict(load_scenario(str(SCENARIOS / f"{name}.json")))
    data["controller"]["k2"] = 0.05
    data["sim"]["duration"] = 120.0
    r = simulate(scenario_from_dict(data))
    assert r.outcome.value == "arrived"


# --- 6: the alpha = 0 tie ----------------------------------------------------------------


def test_obstacle_dead_ahead_is_passed_on_the_left_at_every_rotation():
    sides = []
    for k in range(72):
        a = math.radians(5.0 * k)
        c, s = math.cos(a), math.sin(a)
        ox, oy = c * 10.0, s * 10.0
        tx, ty = c * 20.0, s * 20.0
        sc = scenario((0.0, 0.0), (tx, ty), [(ox, oy, 1.0)], duration=3.0)
        sc_data = scenario_to_dict(sc)
        sc_data["start"]["heading_deg"] = 5.0 * k
        fleet = Fleet([scenario_from_dict(sc_data)], halt=True, log=False)
        fleet.advance(2600)  # detection at 8 m, activation at 6 m from 2 m/s
        act = [e for e in fleet.events(0) if e.type == "activate"]
        assert act, k
        sides.append(act[0].side)
    assert set(sides) == {"left"}


# --- 7: a zero completion margin ---------------------------------------------------------


def test_zero_completion_margin_is_refused_with_its_field():
    data = scenario_to_dict(load_scenario(str(SCENARIOS / "paper-single-left.json")))
    data["controller"]["completion_margin_deg"] = 0.0
    with pytest.raises(InvalidInput) as err:
        scenario_from_dict(data)
    assert "completion_margin" in str(err.value)


# --- 8: the gain warning knows the stopping distance -------------------------------------


def test_gain_warning_when_the_vehicle_cannot_stop_within_d_active():
    sc = scenario((0.0, 0.0), (30.0, 0.0), [(15.0, 0.0, 7.0)], duration=60.0,
                  d_detect=8.0, d_active=8.0, radius_max=7.0)
    warnings = gain_bounds(sc.controller, sc.vehicle).warnings
    assert any("stop" in w for w in warnings), warnings
    # the paper's own numbers leave room to stop: no such warning
    paper = load_scenario(str(SCENARIOS / "paper-single-left.json"))
    assert not any("stop" in w for w in gain_bounds(paper.controller, paper.vehicle).warnings)


# --- 9: the clearance of a collided run --------------------------------------------------


def test_collided_run_reports_a_negative_clearance():
    # collisions are seen at the guidance rate, often micrometres in: the report
    # keeps the sign and the size, where rounding to 0.01 mm gave -0.0
    start, target, obstacles = u_shape(8.0, 3.0, 5.0)
    r = simulate(scenario(start, target, obstacles, duration=30.0))
    shallow = replace(r, min_clearance=-2.2e-6)
    reported = shallow.to_dict()["min_clearance"]
    assert reported < 0.0
    assert math.isclose(reported, -2.2e-6, rel_tol=1e-3)


# --- the barrier outside the cone's edge ----------------------------------------------


def test_blocked_line_approach_slows_towards_a_sphere_it_closes_on():
    # A forest of the example batch (field 50, exact): the vehicle stalls on one trunk's
    # boundary (beta = 90 deg, so eq. 24's speed is 0), then takes the blocked-line
    # approach at v0 with the heading swinging at the full yaw rate; its heading stays
    # just outside the next trunk's cone, so the barrier on spheres the heading runs
    # into never held, and it closed at 2 m/s to 9 cm before the merged group was
    # activated, too late (collided at 27.35 s). The barrier now holds, outside avoid
    # and coast, towards every sphere the set point closes on.
    trunks = [((4.958335518614387, 14.158680078317982), 1.130831466244245, 21.323242946395794),
              ((5.442537754538778, 10.722647098189135), 1.271214051283566, 15.010001828699933),
              ((9.803179056060394, 13.467374329730003), 1.0572012838284564, 13.264975248110128)]
    r = simulate(scenario_from_dict({
        "name": "forest-50", "start": {"position": [1, 1, 10], "speed": 2.0},
        "target": {"position": [11, 23, 10]},
        "obstacles": [{"id": f"O{k + 1}", "shape": "cylinder", "position": [x, y, 0.0],
                       "radius": radius, "height": height}
                      for k, ((x, y), radius, height) in enumerate(trunks)],
        "sim": {"duration": 60.0},
    }))
    assert r.outcome == Outcome.ARRIVED
    assert r.min_clearance > 0.0


def test_barrier_allows_for_the_velocity_loops_lag():
    # A field of 10 spheres (8-15 density of the clutter benchmark, seed 2018, field
    # 612): in avoid, the group's edge member changes from sphere to sphere while the
    # set point speeds up towards a neighbour (O6) whose cone the heading is not in;
    # once the barrier on the set point binds (0.18 m/s at 0.18 m), the vehicle still
    # flies at 1.1 m/s and the velocity loop's lag (1/kp_velocity = 0.4 s) carries it
    # in (collided at 8.62 s). The barrier now holds the vehicle's own closing speed
    # under barrier_rate x clearance, the lag accounted for, towards every sphere but
    # the one whose cone's edge the paper's avoid and coast fly.
    field = [(6.4872831663886625, 12.143170053608147, 1.2890388292252533),
             (0.41165621888198345, 7.782081533260058, 1.4675239232938073),
             (10.149029937560112, 6.971958019505605, 2.3007281759612326),
             (6.1574393422982325, 18.67595187406537, 1.8499867218021877),
             (1.5499757148908007, 17.87254800303024, 1.1833431517447606),
             (3.543754898997859, 11.188408072939733, 0.5410460648374358),
             (0.03661581604577435, 14.785407611352115, 1.1126907520646683),
             (10.126872911236852, 11.339414485402251, 1.229100017633086),
             (4.349271715115263, 3.736873397429353, 1.4204634588458973),
             (3.1016379308862874, 13.408709645400485, 1.1943402187865881)]
    sc = scenario((1.0, 1.0), (11.0, 23.0), field, duration=90.0)
    data = scenario_to_dict(sc)
    data["start"]["speed"] = 2.0
    r = simulate(scenario_from_dict(data))
    assert r.outcome == Outcome.ARRIVED
    assert r.min_clearance > 0.0


# --- the escape ------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["paper-single-left", "paper-single-right",
                                  "paper-multi-18-24", "paper-multi-20-22"])
def test_paper_runs_never_engage_the_escape(name):
    sc = load_scenario(str(SCENARIOS / name) + ".json")
    data = scenario_to_dict(sc)
    data["controller"]["escape"] = "none"
    with_escape = simulate(sc)
    without = simulate(scenario_from_dict(data))
    assert "follow" not in [e.type for e in with_escape.events]
    assert [e.to_dict() for e in with_escape.events] == [e.to_dict() for e in without.events]
    assert with_escape.path_length == without.path_length


def test_escape_leaves_a_u_shape_the_paper_law_is_stuck_in():
    start, target, obstacles = u_shape(12.0, 3.0, 1.0)
    stuck = simulate(scenario(start, target, obstacles, duration=600.0, escape="none"))
    assert stuck.outcome.value == "stuck"
    escaped = simulate(scenario(start, target, obstacles, duration=120.0, escape="follow"))
    kinds = [e.type for e in escaped.events]
    assert "follow" in kinds and "leave_follow" in kinds
    assert escaped.outcome.value == "arrived"
    assert escaped.min_clearance > 0.0
