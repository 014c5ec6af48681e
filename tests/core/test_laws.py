"""The laws beside the paper's: their closed-form pieces, and what they do on moving obstacles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SCENARIOS

from quadavoid_app.core import LAWS, simulate
from quadavoid_app.core.guidance.laws import apf_repulsion, vo_time_to_collision
from quadavoid_app.core.guidance.perceive import relative_alpha
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import load_scenario, scenario_from_dict, scenario_to_dict


def scenario(law, obstacles, duration=60.0, safety="brake"):
    return scenario_from_dict({
        "name": "t", "start": {"position": [0, 0, 10]}, "target": {"position": [40, 0, 10]},
        "obstacles": obstacles, "controller": {"law": law, "safety": safety},
        "sim": {"duration": duration}})


# --- closed forms ------------------------------------------------------------------------

def test_apf_repulsion_points_away_with_the_firas_magnitude():
    eta, rho0, R = 4.0, 6.0, 1.5
    px, py, ox, oy = 3.0, 4.0, 0.0, 0.0  # 5 m from the centre, clearance 3.5 m
    vx, vy = apf_repulsion(px, py, ox, oy, R, rho0, eta)
    rho = 5.0 - R
    expected = eta * (1.0 / rho - 1.0 / rho0) / rho ** 2
    assert math.hypot(vx, vy) == pytest.approx(expected, rel=1e-12)
    assert (vx / math.hypot(vx, vy), vy / math.hypot(vx, vy)) == pytest.approx((0.6, 0.8))
    # nothing beyond the influence distance, and growing as the clearance shrinks
    assert apf_repulsion(10.0, 0.0, 0.0, 0.0, R, rho0, eta) == (0.0, 0.0)
    near = math.hypot(*apf_repulsion(2.0, 0.0, 0.0, 0.0, R, rho0, eta))
    assert near > math.hypot(vx, vy)


def test_vo_membership_of_a_velocity():
    # obstacle 10 m ahead on x, boundary radius 2 m
    ttc = vo_time_to_collision(10.0, 0.0, 2.0, 0.0, 2.0)
    assert ttc == pytest.approx(4.0)  # reaches the circle 8 m away at 2 m/s
    assert vo_time_to_collision(10.0, 0.0, -2.0, 0.0, 2.0) == math.inf  # moving away
    # grazing: the ray's closest approach is just outside / just inside the circle
    tan = math.tan(math.asin(2.0 / 10.0))
    assert vo_time_to_collision(10.0, 0.0, 1.0, tan * 1.001, 2.0) == math.inf
    assert vo_time_to_collision(10.0, 0.0, 1.0, tan * 0.999, 2.0) < math.inf
    # an obstacle coming head-on makes standing still a collision at the closing speed
    assert vo_time_to_collision(10.0, 0.0, 0.0 - (-1.0), 0.0, 2.0) == pytest.approx(8.0)


def test_relative_cone_reduces_to_the_static_one_at_rest():
    rng = np.random.default_rng(3)
    for _ in range(100):
        alpha, psi, psi_mo = rng.uniform(-math.pi, math.pi, 3)
        vx, vy = rng.uniform(-3, 3, 2)
        assert relative_alpha(alpha, psi, psi_mo, vx, vy, 0.0, 0.0) == alpha
    # an obstacle moving with the vehicle's velocity component across the bearing
    # turns the relative course: vehicle (2, 0), obstacle (0, -2): relative (2, 2), 45 deg
    assert relative_alpha(0.0, 0.0, 0.0, 2.0, 0.0, 0.0, -2.0) == pytest.approx(math.pi / 4)


def test_the_relative_law_is_the_paper_law_when_every_obstacle_is_at_rest():
    for name in ("paper-single-left", "paper-multi-18-24"):
        sc = load_scenario(str(SCENARIOS / f"{name}.json"))
        data = scenario_to_dict(sc)
        data["controller"]["law"] = "thanh2018-relative"
        a = simulate(sc)
        b = simulate(scenario_from_dict(data))
        assert np.array_equal(a.trajectory.samples, b.trajectory.samples, equal_nan=True)
        assert [e.to_dict() for e in a.events] == [e.to_dict() for e in b.events]


# --- moving obstacles -------------------------------------------------------------------

HEAD_ON = [{"id": "O1", "position": [26, 0.3, 10], "radius": 1.0, "velocity": [-1.0, 0, 0]}]
CROSSING = [{"id": "O1", "position": [18, -9, 10], "radius": 1.0, "velocity": [0, 1.0, 0]}]


@pytest.mark.parametrize("obstacles", [HEAD_ON], ids=["head-on"])
def test_static_assumption_collides_where_the_relative_cone_does_not(obstacles):
    # (a mover crossing from the side, CROSSING, is stepped aside from by every law:
    # tests/core/test_movers_statics.py). The laws alone, without the safety layer, which
    # saves the paper's law here too
    static = simulate(scenario("thanh2018", obstacles, safety="off"))
    relative = simulate(scenario("thanh2018-relative", obstacles, safety="off"))
    assert static.outcome == "collided"
    assert "collision" in [e.type for e in static.events]
    assert simulate(scenario("thanh2018", obstacles)).outcome == "arrived"
    assert relative.outcome == "arrived"
    assert relative.min_clearance > 0.0
    assert "collision" not in [e.type for e in relative.events]


@pytest.mark.parametrize("law", ["apf", "vo"])
def test_laws_without_cones_report_only_what_they_know(law):
    r = simulate(scenario(law, [{"id": "O1", "position": [20, 0.3, 10], "radius": 1.5}]))
    assert r.outcome == "arrived"
    assert r.min_clearance > 0.0
    types = {e.type for e in r.events}
    assert types <= {"detect", "collision", "arrive", "stuck"}
    assert "detect" in types


def test_every_law_flies_the_paper_scenario():
    sc = load_scenario(str(SCENARIOS / "paper-single-left.json"))
    for law in LAWS:
        data = scenario_to_dict(sc)
        data["controller"]["law"] = law
        r = simulate(scenario_from_dict(data))
        assert r.outcome == "arrived", law
        assert r.min_clearance > 0.0, law


def test_unknown_law_names_the_field():
    with pytest.raises(InvalidInput) as exc:
        scenario("rrt", [])
    assert exc.value.field == "controller.law"


def _moving_field(k: int):
    """Field k of examples/batch-laws.json with its obstacles moving, flown by the relative law."""
    import json

    from quadavoid_app.batch.spec import plan_batch

    data = json.loads((SCENARIOS.parent / "examples" / "batch-laws.json").read_text())
    data["random"]["fields"] = k + 1
    data["grid"] = {"random.speed": [[0, 1.0]], "controller.law": ["thanh2018-relative"]}
    run = plan_batch(data, scenario_dir=SCENARIOS).runs[k]
    assert run.field_index == k
    return run.scenario


def test_the_relative_law_does_not_ride_along_a_moving_obstacle_in_coast():
    # Field 39: after leaving O4's cone the relative course drifted back into it; coast held
    # the heading, the radial barrier held the speed along it at zero, and the vehicle rode
    # along O4 at zero clearance (from 12 s) until the contact registered at 17.6 s. Coast
    # now steers a relative course that is back inside the cone onto its edge.
    r = simulate(_moving_field(39))
    assert r.outcome.value == "arrived", (r.outcome, r.end_time)
    assert r.min_clearance > 0.0
    t, modes = r.trajectory.t, r.trajectory.column("mode")
    coasting = float(np.sum(np.diff(t)[[m == "coast" for m in modes[:-1]]]))
    assert coasting < 5.0, coasting  # seconds in coast, not a ride along


def test_the_relative_law_sees_the_relative_course_it_flies():
    # Field 159: with the cones on the last set point's relative velocity, avoidance and
    # approach toggled at every update next to O1 (the set point's relative course left the
    # cone while the vehicle's did not) until it touched O1. On the measured velocity the
    # cone holds the course flown.
    r = simulate(_moving_field(159))
    assert r.outcome.value == "arrived", (r.outcome, r.end_time)
    assert r.min_clearance > 0.0
    activations = [e for e in r.events if e.type == "activate"]
    assert len(activations) < 10, len(activations)


def test_the_relative_law_keeps_off_an_obstacle_closing_from_the_side():
    # Field 63: avoiding O3 in its frame, the vehicle had O2 closing on it from the side at
    # 0.6 m/s; the barrier towards O2 held the vehicle's own speed towards it, and could
    # only brake, so O2's motion pressed the vehicle onto O3 (collision at 10.4 s). The
    # barrier now holds the closing speed relative to each moving obstacle, and may push
    # the set point away from one.
    r = simulate(_moving_field(63))
    assert r.outcome.value == "arrived", (r.outcome, r.end_time)
    assert r.min_clearance > 0.05


def test_the_relative_law_gets_past_a_moving_obstacle_instead_of_along_with_it():
    # Field 168: eq. 24's relative speed k1 Dt cos(beta) vanishes at the boundary; avoiding
    # O4 the vehicle came to rest relative to it and rode along it (without the least
    # relative speed it collided at 10.7 s; with the relative barrier alone, carried along
    # until stuck at 46 s). At least relative_min_speed relative to the obstacle it gets past.
    sc = _moving_field(168)
    r = simulate(sc)
    assert r.outcome.value == "arrived", (r.outcome, r.end_time)
    assert r.arrival_time < 25.0 and r.min_clearance > 0.05
    # (without relative_min_speed it now gets past as well: O4 closes from the side, and
    # the step aside from a mover closing from the side, shaping.sidestep, lets it pass)


def test_the_relative_barrier_keeps_a_clearance_from_a_moving_obstacle():
    # Field 754: held by the barrier at a clearance shrinking towards 0 beside O3 (which it
    # was not avoiding), the vehicle touched O3 at 11.7 s through the inner loop's lag.
    # The barrier now keeps relative_clearance (5 cm) from a moving obstacle.
    r = simulate(_moving_field(754))
    assert r.outcome.value == "arrived", (r.outcome, r.end_time)
    assert r.min_clearance > 0.02


# --- the barrier on the closing speed relative to a moving obstacle ----------------------

def _barrier_state(obstacles, v_max=5.0):
    """P, OBS, OF and the active row for one vehicle at the origin beside ``obstacles``:
    (bearing [rad], clearance Dt - R [m], velocity (vx, vy) [m/s]) each, R = 1 m."""
    from quadavoid_app.core import layout as L
    from quadavoid_app.core.guidance.perceive import N_SI, SI_ACTIVE

    m = len(obstacles)
    P = np.zeros((1, L.N_P))
    P[0, L.P_BARRIER], P[0, L.P_KPV], P[0, L.P_VMAX], P[0, L.P_REL_CLEAR] = 2.0, 2.5, v_max, 0.05
    OBS = np.zeros((1, m, L.N_OB))
    OF = np.zeros((1, m, L.N_OF))
    active = np.zeros((N_SI, m), dtype=np.int64)
    for j, (psi, c, (ovx, ovy)) in enumerate(obstacles):
        OBS[0, j, L.OB_VX], OBS[0, j, L.OB_VY] = ovx, ovy
        OF[0, j, L.OF_PSI_MO], OF[0, j, L.OF_R], OF[0, j, L.OF_DT] = psi, 1.0, 1.0 + c
        active[SI_ACTIVE, j] = 1
    return P, OBS, OF, active


def _bound(psi, c, ov, v):
    """b of the half-plane n . v_sp <= b: the set point's speed towards the obstacle may be
    its own plus (1 - 2 lam / kp) w_r + lam^2 (c - 0.05) / kp, w_r the closing speed."""
    n = np.array([math.cos(psi), math.sin(psi)])
    w_r = float(n @ (np.asarray(v) - ov))
    return n, float(n @ ov) + (1 - 2 * 2.0 / 2.5) * w_r + 2.0 ** 2 * (c - 0.05) / 2.5


def test_the_relative_barrier_leaves_static_obstacles_to_the_static_one():
    from quadavoid_app.core.guidance.shaping import relative_barrier

    P, OBS, OF, active = _barrier_state([(0.0, 0.01, (0.0, 0.0))])
    assert relative_barrier(P, OBS, OF, 0, 1, 1.0, 0.0, 1.5, 0.25, active) == (1.5, 0.25)


def test_the_relative_barrier_pushes_away_from_an_obstacle_closing_faster_than_it_flies_away():
    from quadavoid_app.core.guidance.shaping import relative_barrier

    # an obstacle 0.3 m away on +x coming at 1 m/s; the vehicle flies away at 0.2 m/s,
    # and the set point asks for that and 1 m/s sideways
    ob = (0.0, 0.3, (-1.0, 0.0))
    P, OBS, OF, active = _barrier_state([ob])
    ux, uy = relative_barrier(P, OBS, OF, 0, 1, -0.2, 0.0, -0.2, 1.0, active)
    n, b = _bound(*ob, (-0.2, 0.0))
    assert b < -0.2  # braking would not do: it has to fly away faster
    assert n @ (ux, uy) == pytest.approx(b, abs=1e-12)  # on the barrier's line ...
    assert uy == pytest.approx(1.0, abs=1e-12)  # ... the nearest point: the sideways part kept
    # a set point that keeps the barrier is left alone
    assert relative_barrier(P, OBS, OF, 0, 1, -0.2, 0.0, -1.5, 1.0, active) == (-1.5, 1.0)


def test_the_relative_barrier_meets_two_obstacles_closing_at_once():
    from quadavoid_app.core.guidance.shaping import relative_barrier

    # two obstacles closing from ahead-left and ahead-right: the nearest set point that
    # keeps both is where their lines meet (projecting on one alone breaks the other)
    obs = [(math.radians(60), 0.2, (0.0, -0.8)), (math.radians(-60), 0.2, (0.0, 0.8))]
    P, OBS, OF, active = _barrier_state(obs)
    v = (1.0, 0.0)
    ux, uy = relative_barrier(P, OBS, OF, 0, 2, *v, 1.0, 0.0, active)
    for ob in obs:
        n, b = _bound(*ob, v)
        assert n @ (ux, uy) == pytest.approx(b, abs=1e-12)
    assert uy == pytest.approx(0.0, abs=1e-12) and ux < 0.0  # straight back, out of the pincer
