"""The avoidability oracle: an escape it finds keeps clear; a closing ring has none."""

from __future__ import annotations

import math

import numpy as np

from quadavoid_app.avoidability import avoidability, plane_tracks
from quadavoid_app.scenario_io import scenario_from_dict


def _scenario(obstacles, speed=2.0):
    return scenario_from_dict({
        "name": "a", "start": {"position": [0, 0, 10], "speed": speed},
        "target": {"position": [40, 0, 10]}, "obstacles": obstacles,
        "sim": {"duration": 60}})


def test_a_mover_crossing_far_ahead_is_avoidable_and_the_escape_keeps_clear():
    # a sphere crossing the line 20 m ahead, at the time the vehicle would be there
    sc = _scenario([{"id": "O1", "position": [20, -10, 10], "radius": 1.0,
                     "velocity": [0, 1.0, 0]}])
    found = avoidability(sc, horizon=20.0)
    assert found.avoidable and found.clearance is not None and found.clearance > 0.0
    # the escape starts where the vehicle does, keeps the limits and the clearance
    esc = found.escape
    assert esc is not None and np.allclose(esc[0], [0, 0, 2, 0])
    step = 20.0 / (len(esc) - 1)
    assert np.all(np.linalg.norm(esc[:, 2:], axis=1) <= sc.controller.max_speed + 1e-9)
    dv = np.linalg.norm(np.diff(esc[:, 2:], axis=0), axis=1)
    assert np.all(dv <= sc.controller.max_accel * step + 1e-9)
    times = step * np.arange(len(esc))
    centres, radii = plane_tracks(sc, times)
    gap = np.linalg.norm(esc[:, None, :2] - centres, axis=2) - radii
    assert gap.min() > 0.0


def test_a_ring_closing_in_from_every_side_is_unavoidable():
    # twelve spheres 7 m round the start, touching one another, all coming in at 2 m/s:
    # there is no gap to leave by and nowhere to wait
    n, ring, r = 12, 7.0, 7.0 * math.sin(math.pi / 12)
    obstacles = []
    for k in range(n):
        a = 2 * math.pi * k / n
        obstacles.append({"id": f"O{k + 1}", "radius": r,
                          "position": [ring * math.cos(a), ring * math.sin(a), 10],
                          "velocity": [-2 * math.cos(a), -2 * math.sin(a), 0]})
    found = avoidability(_scenario(obstacles, speed=0.0), horizon=10.0)
    assert not found.avoidable and found.escape is None


def test_a_sphere_at_rest_dead_ahead_is_avoidable_by_braking_and_too_close_is_not():
    # at 2 m/s the vehicle stops within 2 m at 1 m/s^2 and can turn away in time
    far = _scenario([{"id": "O1", "position": [6, 0, 10], "radius": 1.0}])
    assert avoidability(far, horizon=10.0).avoidable
    # 0.5 m of clearance at 5 m/s with 1 m/s^2: neither braking nor turning is in time,
    # whatever the heading change
    near = scenario_from_dict({
        "name": "a", "start": {"position": [0, 0, 10], "speed": 5.0},
        "target": {"position": [40, 0, 10]},
        "obstacles": [{"id": "O1", "position": [3.0, 0, 10], "radius": 2.0}],
        "controller": {"max_accel": 1.0}, "sim": {"duration": 60}})
    assert not avoidability(near, horizon=10.0).avoidable



def test_a_field_at_rest_is_judged_on_the_brake_alone_with_the_same_verdict(monkeypatch):
    # A default batch asks the oracle of every field; where nothing moves, the brake to rest
    # decides it once the vehicle has stopped (nothing changes after that), and the
    # obstacles are taken where they stand, not tracked over the 25 s horizon.
    import quadavoid_app.avoidability as A

    sc = _scenario([{"id": "O1", "position": [6, 0.5, 10], "radius": 1.0},
                    {"id": "O2", "position": [3, -4, 10], "radius": 2.0}])
    asked: list[int] = []
    tracks = A.plane_tracks
    monkeypatch.setattr(A, "plane_tracks", lambda s, t: asked.append(len(t)) or tracks(s, t))
    found = A.avoidability(sc)
    assert found.avoidable and not asked, asked
    # the same as the whole first try: the brake flown over the whole horizon
    full = tracks(sc, 0.1 * np.arange(len(found.escape) * 5 - 4))
    esc = found.escape
    gap = np.linalg.norm(esc[:, None, :2] - full[0][::5], axis=2) - full[1][::5]
    assert gap.min() > 0.0 and np.allclose(esc[-1, 2:], 0.0)
    assert np.allclose(esc[-1, :2], esc[len(esc) // 2, :2])  # at rest, and staying there


def test_many_fields_at_rest_at_once_give_the_single_verdicts():
    # a batch judges its block's fields at rest together; where the brake touches or
    # anything moves, the whole search of each field decides, as it does alone
    from quadavoid_app.avoidability import avoidable_at_rest

    fields = [_scenario([{"id": "O1", "position": [6, 0.5, 10], "radius": 1.0},
                         {"id": "O2", "position": [3, -4, 10.4], "radius": 2.0}]),
              _scenario([]),
              _scenario([{"id": "O1", "position": [3.0, 0, 10], "radius": 2.0}], speed=5.0),
              _scenario([{"id": "O1", "position": [20, -10, 10], "radius": 1.0,
                          "velocity": [0, 1.0, 0]}]),
              _scenario([{"id": "C", "shape": "cylinder", "position": [5, 1.5, 0],
                          "radius": 0.5, "height": 20}])]
    quick = avoidable_at_rest(fields, [25.0] * len(fields))
    assert quick == [True, True, None, None, True]
    assert [avoidability(sc).avoidable for sc in fields] == [True, True, False, True, True]
