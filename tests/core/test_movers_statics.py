"""Movers and spheres at rest together: evading a mover never drives the vehicle into a
sphere at rest, and a mover overtaking the vehicle is stepped aside from."""

from __future__ import annotations

import numpy as np
import pytest

from quadavoid_app.core import LAWS, simulate
from quadavoid_app.scenario_io import scenario_from_dict


def _scenario(obstacles, law="thanh2018-relative"):
    return scenario_from_dict({
        "name": "m", "start": {"position": [0, 0, 10]}, "target": {"position": [40, 0, 10]},
        "obstacles": obstacles, "controller": {"law": law}, "sim": {"duration": 90}})


def _hit(r):
    return next((e.obstacle for e in r.events if e.type == "collision"), None)


def test_a_slow_mover_turning_onto_the_vehicle_does_not_squeeze_it_into_a_sphere():
    # A sphere at 0.7 m/s (0.35x cruise) runs beside the line, then turns across it just
    # past a sphere at rest. Avoiding the mover in its frame, the relative law's set point
    # (the mover's velocity plus its own) and the barrier's push away from the mover were
    # held under no bound towards the sphere at rest: the vehicle was pressed onto O2 and
    # touched it. The spheres at rest are half-planes of the same barrier now.
    r = simulate(_scenario([
        {"id": "O1", "radius": 1.117, "path": {
            "waypoints": [[16.278, -3.190, 10], [21.169, -2.990, 10], [25.490, 39.444, 10]],
            "speed": 0.704, "loop": False}},
        {"id": "O2", "radius": 0.588, "position": [19.251, 2.114, 10]},
    ]))
    assert r.outcome.value == "arrived", (r.outcome, _hit(r), r.end_time)
    assert r.min_clearance > 0.0


def test_evading_a_mover_head_on_does_not_drive_the_vehicle_into_a_sphere_at_rest():
    # A sphere coming head-on at 2.6 m/s (1.3x cruise) with a sphere at rest beside the
    # line where they meet. The relative law flew its avoidance in the mover's frame, its
    # set point the mover's velocity plus its own, and only its own part was held under
    # the static barrier: it swerved round the mover straight into O2 at speed.
    r = simulate(_scenario([
        {"id": "O1", "radius": 0.763, "position": [57.332, 5.737, 10],
         "velocity": [-2.633, -0.463, 0]},
        {"id": "O2", "radius": 1.385, "position": [9.720, -1.474, 10]},
    ]))
    assert r.outcome.value == "arrived", (r.outcome, _hit(r), r.end_time)
    assert r.min_clearance > 0.0
    # the set point never pointed into O2 faster than the static barrier allows: the
    # closing speed on it stays under barrier_rate x clearance plus the inner loop's lag
    # (a fast swerve into it would show as a closing speed far above that)
    tr = r.trajectory
    x, y, vx, vy = (np.asarray(tr.raw(k)) for k in ("x", "y", "vx", "vy"))
    dx, dy = 9.720 - x, -1.474 - y
    d = np.hypot(dx, dy)
    closing = (vx * dx + vy * dy) / d
    clearance = d - 1.385 - 0.35
    near = clearance < 0.5
    assert near.any() and np.all(closing[near] < 2.0 * clearance[near] + 0.3)


@pytest.mark.parametrize("law", LAWS)
def test_a_faster_mover_overtaking_from_behind_is_stepped_aside_from(law):
    # A sphere at 3 m/s (1.5x cruise) 10 m behind the vehicle on its line: no cone of the
    # heading holds it, so the paper's law and APF flew on until it ran into them. Every
    # law now steps aside across its motion and lets it pass.
    r = simulate(_scenario([{"id": "O1", "position": [-10, 0.2, 10], "radius": 1.0,
                             "velocity": [3.0, 0, 0]}], law))
    assert r.outcome.value == "arrived", (r.outcome, _hit(r), r.end_time)
    assert r.min_clearance > 0.1
    # aside, not ahead of it: the vehicle is off the mover's line when it passes
    tr = r.trajectory
    t, x, y = np.asarray(tr.t), np.asarray(tr.raw("x")), np.asarray(tr.raw("y"))
    ox = -10 + 3.0 * t
    passing = np.argmin(np.abs(ox - x))
    assert abs(y[passing] - 0.2) > 1.35


def test_the_relative_law_steps_aside_from_an_overtaker_while_another_comes_head_on():
    # O1 overtakes at 2.8 m/s from behind while O2 comes head-on at 2.5 m/s. In O1's frame
    # the relative law outran it at its speed plus its own, left its cone at once, handed
    # back to the approach, was caught up and activated again (six times in 6 s), until
    # the two closed on it from both ends and O1 hit it. It now steps aside across O1's
    # motion once the closest approach is near, and lets it pass.
    r = simulate(_scenario([
        {"id": "O1", "radius": 0.743, "position": [-6.438, 2.060, 10],
         "velocity": [2.833, -0.271, 0]},
        {"id": "O2", "radius": 0.542, "position": [45.140, 0.089, 10],
         "velocity": [-2.496, -0.011, 0]},
        {"id": "O3", "radius": 1.054, "position": [24.711, -4.244, 10]},
    ]))
    assert r.outcome.value == "arrived", (r.outcome, _hit(r), r.end_time)
    assert r.min_clearance > 0.1


def test_overtaken_in_a_gap_between_spheres_the_vehicle_dodges_instead_of_being_squeezed():
    # A sphere at 2.6 m/s (1.3x cruise) overtakes the vehicle just as it passes between
    # two spheres at rest. Fleeing it in its frame and held off O4 by the barrier, the
    # relative law was pressed onto O4 (the step aside had no room there). The dodge looks
    # ahead at the mover and the spheres at rest together and steps out of the mover's way
    # where there is room.
    r = simulate(_scenario([
        {"id": "O1", "radius": 1.159, "position": [-4.963, 0.274, 10.0],
         "velocity": [2.639, -0.087, 0.0]},
        {"id": "O4", "radius": 1.325, "position": [9.521, -2.746, 10.0]},
        {"id": "O6", "radius": 1.372, "position": [16.097, 0.534, 10.0]},
        {"id": "O7", "radius": 1.323, "position": [10.32, -4.32, 10.0]},
        {"id": "O9", "radius": 0.912, "position": [9.051, 0.966, 10.0]},
    ]))
    assert r.outcome.value == "arrived", (r.outcome, _hit(r), r.end_time)
    assert r.min_clearance > 0.0


def test_between_a_mover_from_behind_and_one_head_on_the_vehicle_gets_out_of_both_ways():
    # One sphere overtakes the vehicle from behind (2.7 m/s) while another comes head-on
    # (2.1 m/s): the relative law, answering one tracked obstacle at a time, slowed to a
    # stop between them and was run into from behind.
    r = simulate(_scenario([
        {"id": "O1", "radius": 0.854, "position": [-6.55, -2.97, 10.0],
         "velocity": [2.657, 0.327, 0.0]},
        {"id": "O2", "radius": 1.14, "position": [10.351, 17.73, 10.0],
         "velocity": [0.939, -1.788, 0.0]},
        {"id": "O3", "radius": 0.98, "position": [36.387, -5.134, 10.0],
         "velocity": [-2.037, 0.516, 0.0]},
        {"id": "O4", "radius": 0.567, "position": [24.198, -16.323, 10.0],
         "velocity": [-0.527, 1.699, 0.0]},
    ]))
    assert r.outcome.value == "arrived", (r.outcome, _hit(r), r.end_time)
    assert r.min_clearance > 0.1
