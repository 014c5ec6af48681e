"""How runs end: terminal events kept whatever the event buffer holds, same-instant
chatter coalesced, and the escape that ends (core/guidance/events.py, escape.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from quadavoid_app.core import Fleet, Obstacle
from quadavoid_app.core import layout as L
from quadavoid_app.core.guidance.events import event
from quadavoid_app.scenario_io import scenario_from_dict


def _scene(obstacles, duration=20.0):
    return scenario_from_dict({
        "name": "e", "start": {"position": [0, 0, 10]}, "target": {"position": [20, 0, 10]},
        "obstacles": [{"id": f"O{k}", "position": [x, y, 10], "radius": r}
                      for k, (x, y, r) in enumerate(obstacles)],
        "sim": {"duration": duration}})


def test_a_collision_is_recorded_whatever_the_buffer_holds():
    # three spheres detected at t = 0 fill a buffer of three; the third is dropped onto
    # the vehicle (as a live edit may), so the collision comes in the same update
    sc = _scene([(6.0, 4.0, 1.0), (6.0, -4.0, 1.0), (12.0, 0.0, 1.0)])
    sc = dataclasses.replace(sc, obstacles=sc.obstacles[:2] + (Obstacle("O2", (0.3, 0.0, 10.0), 0.5),))
    fleet = Fleet([sc], halt=True, log=False, event_capacity=3)
    fleet.run()
    res = fleet.result(0)
    assert res.outcome.value == "collided"
    kinds = [e.type for e in res.events]
    assert kinds[-1] == "collision" and kinds.count("detect") == 2
    assert any("not recorded" in w for w in res.warnings)  # the dropped detect is counted


def test_a_terminal_event_takes_the_place_of_the_newest_other_one_when_all_is_full():
    EV = np.zeros((1, 4, L.N_EV))
    CI = np.zeros((1, L.N_CI), dtype=np.int64)
    for k in range(6):
        event(EV, CI, 0, 0.01 * k, L.EVT_DETECT, k, 1.0, 0)
    assert CI[0, L.CI_NEV] == 2  # two slots kept for the ending
    event(EV, CI, 0, 1.0, L.EVT_ARRIVE, -1, 0.1, 0)
    event(EV, CI, 0, 2.0, L.EVT_ARRIVE, -1, 0.1, 0)
    event(EV, CI, 0, 3.0, L.EVT_COLLISION, 1, 0.1, 0)
    kinds = list(EV[0, :CI[0, L.CI_NEV], L.EV_TYPE])
    assert kinds == [L.EVT_DETECT, L.EVT_ARRIVE, L.EVT_ARRIVE, L.EVT_COLLISION]
    assert CI[0, L.CI_EV_LOST] == 4 + 1


def test_an_avoidance_completed_and_begun_again_at_once_is_coalesced():
    EV = np.zeros((1, 16, L.N_EV))
    CI = np.zeros((1, L.N_CI), dtype=np.int64)
    event(EV, CI, 0, 1.0, L.EVT_ACTIVATE, 3, 2.0, L.SIDE_LEFT)
    for t in (1.5, 1.51, 1.52):  # the chatter: out of the cone, complete, in again, each update
        event(EV, CI, 0, t, L.EVT_LEAVE_CONE, 3, 0.5, L.SIDE_LEFT)
        event(EV, CI, 0, t, L.EVT_COMPLETE, 3, 0.5, L.SIDE_LEFT)
        event(EV, CI, 0, t, L.EVT_ACTIVATE, 3, 1.0, L.SIDE_LEFT)
    assert CI[0, L.CI_NEV] == 1 and CI[0, L.CI_EV_LOST] == 0
    # another member, or another side, is a new avoidance: kept
    event(EV, CI, 0, 2.0, L.EVT_COMPLETE, 3, 0.5, L.SIDE_LEFT)
    event(EV, CI, 0, 2.0, L.EVT_ACTIVATE, 4, 1.0, L.SIDE_LEFT)
    event(EV, CI, 0, 2.5, L.EVT_COMPLETE, 4, 0.5, L.SIDE_LEFT)
    event(EV, CI, 0, 2.5, L.EVT_ACTIVATE, 4, 1.0, L.SIDE_RIGHT)
    assert CI[0, L.CI_NEV] == 5


def test_an_escape_that_cannot_get_on_ends_stuck_not_in_a_timeout():
    # T inside a closed ring of overlapping spheres (unreachable): the escape engages and
    # wanders round the ring, replanning as it goes, its state never quite the same; it
    # flew on to the 900 s limit. Now it ends stuck, no progress for five stuck windows.
    ring = [(4.0 * math.cos(2 * math.pi * k / 12), 4.0 * math.sin(2 * math.pi * k / 12), 1.0)
            for k in range(12)]
    sc = scenario_from_dict({
        "name": "ring", "start": {"position": [-8, 0, 10]}, "target": {"position": [0, 0, 10]},
        "obstacles": [{"id": f"O{k}", "position": [x, y, 10], "radius": r}
                      for k, (x, y, r) in enumerate(ring)],
        "controller": {"escape": "follow"}, "sim": {"duration": 900.0}})
    fleet = Fleet([sc], halt=True, log=False)
    fleet.run()
    res = fleet.result(0)
    assert res.outcome.value == "stuck"
    engaged = [e.t for e in res.events if e.type == "follow"]
    stuck = [e for e in res.events if e.type == "stuck"]
    assert engaged and stuck and stuck[-1].reason == "no progress"
    window = sc.controller.stuck_window
    assert 5 * window < res.end_time - engaged[0] <= 10 * window + 1.0
