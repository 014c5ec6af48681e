"""The paper's four simulations reproduced within the tolerances of docs/method.md's reproduction table."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SCENARIOS

from quadavoid_app.core import simulate
from quadavoid_app.scenario_io import load_scenario

PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]


@pytest.fixture(scope="module")
def runs():
    return {name: simulate(load_scenario(str(SCENARIOS / f"{name}.json"))) for name in PAPER}


def first(result, kind, obstacle=None):
    for ev in result.events:
        if ev.type == kind and (obstacle is None or ev.obstacle == obstacle):
            return ev
    raise AssertionError(f"no {kind} event in {[e.type for e in result.events]}")


@pytest.mark.parametrize(
    "name, side, t_detect, t_activate, t_leave, t_complete",
    [
        ("paper-single-left", "left", 3.9, 4.9, 13.6, 14.07),
        ("paper-single-right", "right", None, 4.9, 13.67, 14.12),
    ],
)
def test_single_obstacle_timeline(runs, name, side, t_detect, t_activate, t_leave, t_complete):
    r = runs[name]
    if t_detect is not None:
        assert abs(first(r, "detect", "O1").t - t_detect) <= 0.3
    act = first(r, "activate", "O1")
    assert abs(act.t - t_activate) <= 0.3
    assert act.side == side
    assert 5.8 <= act.distance <= 6.0
    leave = first(r, "leave_cone", "O1")
    assert abs(leave.t - t_leave) <= 1.0
    assert 75.0 <= abs(leave.alpha_deg) <= 88.0
    assert math.copysign(1, leave.alpha_deg) == (1 if side == "left" else -1)
    assert abs(first(r, "complete", "O1").t - t_complete) <= 1.0
    # one avoidance, no chatter: a single activate and a single leave
    assert [e.type for e in r.events].count("activate") == 1
    assert [e.type for e in r.events].count("leave_cone") == 1


def test_single_left_alpha_tracks_beta_plus(runs):
    tr = runs["paper-single-left"].trajectory
    mode = np.array(tr.column("mode"))
    avoid = mode == "avoid"
    assert avoid.sum() > 100
    beta = tr.column("beta")[avoid]
    assert np.all(beta > 0)  # beta+ : passing left
    e = tr.column("e")[avoid]
    # the Lyapunov law drives e towards 0 (up to the completion margin)
    assert abs(e[-1]) < 0.1 * abs(e[5])


@pytest.mark.parametrize(
    "name, obstacle, side",
    [("paper-multi-18-24", "O1", "left"), ("paper-multi-20-22", "O3", "right")],
)
def test_multi_obstacle_side_and_member(runs, name, obstacle, side):
    r = runs[name]
    act = first(r, "activate")
    assert act.obstacle == obstacle
    assert act.side == side
    tracked = {e.obstacle for e in r.events if e.type == "activate"}
    assert tracked == {obstacle}


@pytest.mark.parametrize("name", PAPER)
def test_arrives_safely_within_limits(runs, name):
    r = runs[name]
    sc = load_scenario(str(SCENARIOS / f"{name}.json"))
    assert r.outcome.value == "arrived"
    assert r.min_clearance >= -0.01
    tr = r.trajectory
    last = tr.samples[-1]
    pos = np.array([tr.column("x")[-1], tr.column("y")[-1]])
    assert np.linalg.norm(pos - np.array(sc.target[:2])) <= sc.controller.arrive_radius
    assert tr.column("speed")[-1] <= sc.controller.arrive_speed
    assert np.nanmax(tr.column("speed")) <= sc.controller.max_speed
    assert np.nanmax(np.abs(tr.column("yaw_rate"))) <= 100.0
    assert np.nanmax(np.abs(tr.column("omega_cmd"))) <= 100.0 + 1e-9
    assert np.all(tr.column("clearance") >= -0.01)
    # altitude held at h = 10 m
    assert np.nanmax(np.abs(tr.column("z") - 10.0)) < 0.05
    assert last is not None


@pytest.mark.parametrize("name", PAPER)
def test_speed_drops_near_obstacles_and_recovers(runs, name):
    tr = runs[name].trajectory
    mode = np.array(tr.column("mode"))
    speed = tr.column("speed")
    assert speed[mode == "avoid"].min() < 0.5
    approach = (mode == "approach") & (tr.column("t") < tr.column("t")[-1] - 3.0)
    assert approach.any()
    assert abs(np.max(speed[approach]) - 2.0) < 0.1  # back to cruise speed (small overshoot)
