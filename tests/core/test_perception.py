"""Imperfect perception: the guidance sees the obstacles as they were a latency ago, in
frames held at their rate, noisy, biased and sometimes missed, and its own state noisy;
all of it seeded; the monitors measure the truth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from quadavoid_app.core import Fleet, Obstacle, PerceptionParams, Scenario, simulate
from quadavoid_app.core import layout as L
from quadavoid_app.core.guidance.estimate import HIDDEN, estimate, own_estimate
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import load_named_scenario, scenario_from_dict, scenario_to_dict

MOVER = Scenario("mover", (0.0, 0.0, 10.0), (30.0, 0.0, 10.0),
                 (Obstacle("O1", (10.0, 5.0, 10.0), 1.0, velocity=(0.5, -0.25, 0.0)),
                  Obstacle("O2", (20.0, -4.0, 10.0), 1.5)))


def _seen(sc: Scenario, t: float) -> np.ndarray:
    """The estimate of sc's obstacles at time t: OBE's rows of its one vehicle."""
    fleet = Fleet([sc])
    from quadavoid_app.core.guidance.motion import move_obstacles

    move_obstacles(fleet.OBS, fleet.NOBS, 0, t)
    estimate(fleet.OBS, fleet.OBE, fleet.NOBS, fleet.P, 0, t)
    return fleet.OBE[0, :2].copy()


def _truth(sc: Scenario, t: float) -> np.ndarray:
    fleet = Fleet([sc])
    from quadavoid_app.core.guidance.motion import move_obstacles

    move_obstacles(fleet.OBS, fleet.NOBS, 0, t)
    return fleet.OBS[0, :2].copy()


@pytest.mark.parametrize("latency", [0.05, 0.3, 1.25])
def test_latency_shifts_the_guidance_s_view_by_exactly_l(latency):
    sc = replace(MOVER, perception=PerceptionParams(latency=latency))
    for t in (2.0, 7.5, 13.37):
        seen = _seen(sc, t)
        then = _truth(sc, t - latency)
        assert np.allclose(seen[:, L.OB_X:L.OB_Z + 1], then[:, L.OB_X:L.OB_Z + 1], rtol=0, atol=1e-12)
        assert not np.allclose(seen[0, L.OB_X], _truth(sc, t)[0, L.OB_X])
    # before the first frame has come through, nothing is seen
    assert (_seen(sc, 0.5 * latency)[:, L.OB_X] == HIDDEN).all()


def test_frames_are_held_at_their_rate_and_their_noise_with_them():
    sc = replace(MOVER, perception=PerceptionParams(rate=4.0, latency=0.1, obstacle_noise=0.2,
                                                   radius_noise=0.1, seed=3))
    # frames at 0, 0.25, 0.5 ...: at t = 1.2 the newest through is the one taken at 1.0
    a, b = _seen(sc, 1.2), _seen(sc, 1.34)
    assert np.array_equal(a, b)
    c = _seen(sc, 1.36)  # 1.36 - 0.1 = 1.26: the frame of 1.25
    assert not np.array_equal(a, c)
    noiseless = _seen(replace(sc, perception=PerceptionParams(rate=4.0, latency=0.1)), 1.2)
    assert np.allclose(noiseless[:, L.OB_X], _truth(sc, 1.0)[:, L.OB_X])
    off = a[:, L.OB_X:L.OB_Z + 1] - noiseless[:, L.OB_X:L.OB_Z + 1]
    assert np.all(off != 0.0) and np.abs(off).max() < 1.2  # 6 sigma


def test_noise_has_its_standard_deviation_bias_its_offset_and_misses_their_rate():
    q = PerceptionParams(obstacle_noise=0.3, obstacle_bias=(0.5, 0.0, -0.2), radius_bias=0.25,
                         miss_probability=0.2, seed=9)
    sc = replace(MOVER, perception=q)
    times = np.arange(1, 2001) * 0.01
    rows = np.array([_seen(sc, t)[1] for t in times[:400]])
    missed = rows[:, L.OB_X] == HIDDEN
    assert 0.14 < missed.mean() < 0.26
    kept = rows[~missed]
    assert kept[:, L.OB_X].mean() == pytest.approx(20.5, abs=0.06)
    assert kept[:, L.OB_Y].std() == pytest.approx(0.3, rel=0.15)
    assert kept[:, L.OB_Z].mean() == pytest.approx(9.8, abs=0.06)
    assert np.all(kept[:, L.OB_R] == 1.75)
    P = Fleet([replace(sc, perception=PerceptionParams(position_noise=0.4, seed=2))]).P
    own = np.array([own_estimate(P, 0, t, 1.0, 2.0, 3.0, 0.0, 0.0) for t in times])
    assert own[:, 0].std() == pytest.approx(0.4, rel=0.1) and np.all(own[:, 3] == 0.0)


def test_the_monitors_measure_the_truth_and_the_same_seed_flies_the_same():
    # a bias that moves the obstacle 6 m to the side: the guidance flies straight into it,
    # and the collision (the truth) is what the run reports
    sc = load_named_scenario("paper-single-left")
    blind = replace(sc, perception=PerceptionParams(obstacle_bias=(6.0, 0.0, 0.0)),
                    controller=replace(sc.controller, safety="off"))
    r = simulate(blind)
    assert r.outcome == "collided" and r.min_clearance < 0.0
    noisy = replace(sc, perception=PerceptionParams(position_noise=0.05, obstacle_noise=0.05, seed=1))
    a, b = simulate(noisy), simulate(noisy)
    c = simulate(replace(noisy, perception=replace(noisy.perception, seed=2)))
    assert np.array_equal(a.trajectory.samples, b.trajectory.samples, equal_nan=True)
    assert not np.array_equal(a.trajectory.samples, c.trajectory.samples, equal_nan=True)
    fleet = Fleet([replace(noisy, perception=replace(noisy.perception, seed=2)), noisy], lockstep=True)
    fleet.run()
    assert fleet.metrics(1)["min_clearance"] == a.min_clearance


@pytest.mark.parametrize("field,value", [
    ("position_noise", -0.1), ("obstacle_noise", -1e-9), ("latency", -0.2), ("rate", -1.0),
    ("miss_probability", 1.5), ("radius_noise", float("nan")), ("seed", 0.5),
    ("obstacle_bias", [0.0, 200.0, 0.0])])
def test_bad_perception_is_refused_naming_the_field(field, value):
    data = scenario_to_dict(load_named_scenario("paper-single-left"))
    data["perception"][field] = value
    with pytest.raises(InvalidInput) as err:
        scenario_from_dict(data)
    assert err.value.field.startswith(f"perception.{field}"), err.value
