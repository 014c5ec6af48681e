"""Wind: the Dryden gusts have the model's spectra and variances, are the same for the
same seed and differ for another, and the airframe's drag carries the vehicle with the
air (a steady wind pushes a hovering vehicle off, and the inner loop holds it near)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.signal import welch

from quadavoid_app.core import Environment, Fleet, WindParams, simulate
from quadavoid_app.core import layout as L
from quadavoid_app.core.noise import normal
from quadavoid_app.core.wind import KNOT, dryden, gust_filter, gust_update, psd
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import load_named_scenario, scenario_from_dict, scenario_to_dict


def _gust_series(axis: int, sigma: float, length: float, airspeed: float, period: float,
                 n: int, seed: int = 11) -> np.ndarray:
    """n samples of one gust axis, flown by the kernel's own update from a stationary start."""
    f = gust_filter(axis, sigma, length, airspeed, period)
    P = np.zeros((1, L.N_P))
    CF = np.zeros((1, L.N_CF))
    P[0, L.P_WSEED] = seed
    P[0, L.P_GUST_C] = 1.0  # u along x, v along y
    P[0, L.P_GUST + 7 * axis:L.P_GUST + 7 * axis + 7] = f.coeffs
    s11, s21, s22 = f.stationary
    z1, z2 = normal(seed, 6 + 2 * axis, 0, 0), normal(seed, 7 + 2 * axis, 0, 0)
    CF[0, L.CF_GUST + 2 * axis] = s11 * z1
    CF[0, L.CF_GUST + 2 * axis + 1] = s21 * z1 + s22 * z2
    out = np.empty(n)
    col = (L.CF_WX, L.CF_WY, L.CF_WZ)[axis]
    for k in range(n):
        gust_update(CF, P, 0, k)
        out[k] = CF[0, col]
    return out


@pytest.mark.parametrize("axis", [0, 1, 2], ids=["u", "v", "w"])
def test_the_gusts_have_the_dryden_spectrum_over_a_long_seeded_run(axis):
    # V / L = 1 rad/s, sampled at 100 Hz for 2^19 samples (5000 corner times): Welch's
    # estimate (255 segments) against the model's one-sided PSD, in six bands from 0.3
    # times the corner frequency to thirty times it, and the variance against sigma^2
    sigma, length, airspeed, period, n = 1.3, 10.0, 10.0, 0.01, 2 ** 19
    x = _gust_series(axis, sigma, length, airspeed, period, n)
    freq, pxx = welch(x, fs=1.0 / period, nperseg=2 ** 12)
    omega = 2.0 * math.pi * freq[1:]
    measured = pxx[1:] / (2.0 * math.pi)  # per Hz -> per rad/s, one-sided both
    model = psd(axis, sigma, length, airspeed, omega)
    edges = np.geomspace(0.3, 30.0, 7)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        band = (omega >= lo) & (omega < hi)
        ratio = measured[band].sum() / model[band].sum()
        assert abs(ratio - 1.0) < 0.15, (lo, hi, ratio)
    assert abs(x.var() / sigma ** 2 - 1.0) < 0.1


def test_the_sampled_filter_has_the_model_covariance_at_every_lag():
    # the exact discretisation: the state's stationary covariance maps through the
    # transition to the continuous model's autocovariance at lags kT
    sigma, length, airspeed, period = 2.0, 50.0, 5.0, 0.05
    for axis in (0, 1):
        a, b, l11, l21, l22, c1, c2 = gust_filter(axis, sigma, length, airspeed, period).coeffs
        s11, s21, s22 = gust_filter(axis, sigma, length, airspeed, period).stationary
        S = np.array([[s11, 0.0], [s21, s22]])
        P0 = S @ S.T
        Q = np.array([[l11, 0.0], [l21, l22]]) @ np.array([[l11, 0.0], [l21, l22]]).T
        F = np.array([[a, b], [0.0, a]])
        assert np.allclose(F @ P0 @ F.T + Q, P0, rtol=1e-9, atol=1e-12)  # stationary
        c = np.array([c2, c1])
        for k in (0, 1, 10, 100):
            lag = c @ np.linalg.matrix_power(F, k) @ P0 @ c
            x = airspeed * k * period / length
            model = sigma ** 2 * math.exp(-x) * (1.0 if axis == 0 else 1.0 - 0.5 * x)
            assert lag == pytest.approx(model, rel=1e-9, abs=1e-12)


def test_the_low_altitude_intensities_and_scales_are_the_spec_s():
    d = dryden("light", 20 * 0.3048)  # at 20 ft
    assert d.sigma[2] == pytest.approx(0.1 * 15 * KNOT)
    k = 0.177 + 0.000823 * 20
    assert d.sigma[0] == pytest.approx(0.1 * 15 * KNOT / k ** 0.4)
    assert d.length[0] == pytest.approx(20 / k ** 1.2 * 0.3048)
    assert d.length[2] == pytest.approx(20 * 0.3048)
    assert dryden("severe", 10.0).sigma[0] == pytest.approx(3 * dryden("light", 10.0).sigma[0])
    assert dryden("none", 10.0).sigma == (0.0, 0.0, 0.0)


def _windy(turbulence="light", seed=0, velocity=(0.0, 0.0, 0.0), name="paper-single-left"):
    sc = load_named_scenario(name)
    return replace(sc, environment=Environment(WindParams(velocity, turbulence, seed)))


def test_the_same_seed_flies_the_same_gusts_and_another_seed_others():
    a = simulate(_windy(seed=4))
    b = simulate(_windy(seed=4))
    c = simulate(_windy(seed=5))
    assert np.array_equal(a.trajectory.samples, b.trajectory.samples, equal_nan=True)
    assert not np.array_equal(a.trajectory.samples, c.trajectory.samples, equal_nan=True)
    # a batch's fleet flies each vehicle's own gusts, whatever flies beside it
    fleet = Fleet([_windy(seed=5), _windy(seed=4)], halt=True, lockstep=True)
    fleet.run()
    assert fleet.metrics(1)["min_clearance"] == a.min_clearance
    assert fleet.metrics(0)["min_clearance"] == c.min_clearance


def test_the_drag_takes_dt_c_over_m_airspeed_times_the_relative_velocity_off():
    from quadavoid_app.core import dynamics

    sc = load_named_scenario("paper-single-left")
    s = (0.0, 0.0, 10.0, 2.0, -1.0, 0.5, 0.1, -0.05, 0.3, 0.0, 0.0, 0.0)
    c = np.array(sc.vehicle.air_drag) / sc.vehicle.mass
    w = (-3.0, 1.0, 0.0)
    dt = 0.001
    after = dynamics.drag(s, (True, *c, *w), dt)
    va = np.array(s[3:6]) - np.array(w)
    assert np.allclose(after[3:6], np.array(s[3:6]) - dt * c * np.linalg.norm(va) * va, rtol=1e-14)
    assert after[:3] == s[:3] and after[6:] == s[6:]
    # without wind: the state itself, to the bit
    assert dynamics.drag(s, dynamics.STILL_AIR, dt) == s


def test_a_steady_crosswind_carries_the_path_downwind_and_the_vehicle_still_arrives():
    still = simulate(load_named_scenario("paper-single-left"))
    windy = simulate(_windy("none", velocity=(-3.0, 0.0, 0.0)))
    assert windy.outcome == "arrived" and still.outcome == "arrived"
    # the flight heads north-north-east, passing west of the obstacle: a wind towards the
    # west drifts it west of the still-air path (and away from the obstacle)
    n = min(len(still.trajectory), len(windy.trajectory)) // 2
    assert (windy.trajectory.raw("x")[:n] - still.trajectory.raw("x")[:n]).mean() < -0.05
    assert windy.min_clearance > still.min_clearance


def test_wind_in_a_file_round_trips_and_bad_wind_is_refused_naming_the_field():
    data = scenario_to_dict(_windy("moderate", 7, (1.0, -2.0, 0.0)))
    sc = scenario_from_dict(data)
    assert sc.environment.wind == WindParams((1.0, -2.0, 0.0), "moderate", 7)
    assert "environment" not in scenario_to_dict(load_named_scenario("paper-single-left"), full=False)
    for path, value in (("turbulence", "gale"), ("seed", -1), ("seed", 1.5), ("velocity", [99, 0, 0])):
        bad = scenario_to_dict(sc)
        bad["environment"]["wind"][path] = value
        with pytest.raises(InvalidInput) as err:
            scenario_from_dict(bad)
        assert err.value.field.startswith(f"environment.wind.{path}"), err.value
