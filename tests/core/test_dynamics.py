"""Eq. 1 as integrated by the kernel: free fall, hover, torques, gyroscopic coupling, RK4 order."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quadavoid_app.core import Fleet, Scenario, dynamics
from quadavoid_app.core import layout as L
from quadavoid_app.core.vecmath import sincos

SC = Scenario("dyn", (0.0, 0.0, 10.0), (10.0, 0.0, 10.0), ())


def params():
    return Fleet([SC]).P


def integrate(x0, u, steps, dt=0.001):
    body = dynamics.body_params(params().reshape(-1), 0, 1)
    s = tuple(float(v) for v in x0)
    for _ in range(steps):
        s_phi, c_phi = sincos(s[L.X_PHI])
        s_th, c_th = sincos(s[L.X_THETA])
        s_psi, c_psi = sincos(s[L.X_PSI])
        s = dynamics.rk4(s, c_phi, s_phi, c_th, s_th, c_psi, s_psi, *u, body, dt)
    return np.array(s)


def reference_deriv(x, u, v=SC.vehicle):
    """Eq. 1 written out again, plainly, as the test's reference."""
    ix, iy, iz = v.inertia
    u1, u2, u3, u4, om = u
    phi, th, psi, dphi, dth, dpsi = x[6:]
    out = np.zeros(12)
    out[0:3] = x[3:6]
    out[3] = (math.cos(phi) * math.sin(th) * math.cos(psi) + math.sin(phi) * math.sin(psi)) * u1 / v.mass
    out[4] = (math.cos(phi) * math.sin(th) * math.sin(psi) - math.sin(phi) * math.cos(psi)) * u1 / v.mass
    out[5] = -v.gravity + math.cos(phi) * math.cos(th) * u1 / v.mass
    out[6:9] = x[9:12]
    out[9] = dth * dpsi * (iy - iz) / ix - v.rotor_inertia / ix * dth * om + v.arm_length / ix * u2
    out[10] = dphi * dpsi * (iz - ix) / iy + v.rotor_inertia / iy * dphi * om + v.arm_length / iy * u3
    out[11] = dphi * dth * (ix - iy) / iz + u4 / iz
    return out


def reference_rk4(x, u, dt):
    k1 = reference_deriv(x, u)
    k2 = reference_deriv(x + 0.5 * dt * k1, u)
    k3 = reference_deriv(x + 0.5 * dt * k2, u)
    k4 = reference_deriv(x + dt * k3, u)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_free_fall():
    x = integrate(np.r_[0, 0, 10, 1, 0, 0, np.zeros(6)], (0.0, 0.0, 0.0, 0.0, 0.0), 1000)
    assert x[2] == pytest.approx(10 - 0.5 * 9.81, abs=1e-9)
    assert x[0] == pytest.approx(1.0, abs=1e-12)


def test_hover_is_an_equilibrium():
    mg = SC.vehicle.mass * SC.vehicle.gravity
    x0 = np.r_[3, 4, 10, np.zeros(9)]
    x = integrate(x0, (mg, 0.0, 0.0, 0.0, 0.0), 2000)
    assert np.allclose(x, x0, atol=1e-9)


def test_yaw_torque_spins_up():
    x = integrate(np.r_[0, 0, 10, np.zeros(9)], (0.0, 0.0, 0.0, 0.01, 0.0), 1000)
    iz = SC.vehicle.inertia[2]
    assert x[L.X_DPSI] == pytest.approx(0.01 / iz, rel=1e-9)
    assert x[L.X_PSI] == pytest.approx(0.5 * 0.01 / iz, rel=1e-9)


@given(st.lists(st.floats(-0.6, 0.6), min_size=6, max_size=6),
       st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6),
       st.floats(0.0, 30.0), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(-0.2, 0.2),
       st.floats(-300.0, 300.0))
def test_one_step_matches_a_plain_rk4_of_eq1(angles_rates, vel, u1, u2, u3, u4, om):
    x0 = np.r_[1.0, 2.0, 10.0, vel[:3], angles_rates]
    x0[6:9] *= 3  # attitudes up to +/-1.8 rad
    u = (u1, u2, u3, u4, om)
    ours = integrate(x0, u, 1)
    ref = reference_rk4(x0, u, 0.001)
    assert np.allclose(ours, ref, rtol=1e-12, atol=1e-12)


def test_rk4_is_fourth_order():
    x0 = np.r_[0, 0, 10, 1, 0.5, 0, 0.3, -0.2, 1.0, 2.0, -1.0, 3.0]
    u = (12.0, 0.3, -0.2, 0.02, 150.0)
    exact = x0.copy()
    for _ in range(4000):
        exact = reference_rk4(exact, u, 0.00025)
    errs = []
    for dt, n in ((0.004, 250), (0.002, 500)):
        x = x0.copy()
        for _ in range(n):
            x = reference_rk4(x, u, dt)
        errs.append(np.max(np.abs(x - exact)))
        ours = integrate(x0, u, n, dt)
        assert np.allclose(ours, x, rtol=1e-10, atol=1e-10)
    assert errs[0] / errs[1] == pytest.approx(16, rel=0.25)


@given(st.floats(-math.pi, math.pi), st.floats(-0.05, 0.05))
def test_rotated_cos_sin_are_exact_to_rounding(a, d):
    c, s = dynamics.rotate(math.cos(a), math.sin(a), d)
    assert c == pytest.approx(math.cos(a + d), abs=2e-16 * 8)
    assert s == pytest.approx(math.sin(a + d), abs=2e-16 * 8)


def test_rotor_speeds_stay_within_the_motor_range():
    f = Fleet([SC], halt=True)
    f.CF[0, L.CF_VSPX] = 50.0  # absurd set point: the mixer must clip
    f.advance(50)
    w = f.CF[0, [L.CF_W1, L.CF_W2, L.CF_W3, L.CF_W4]]
    assert np.all(w >= SC.vehicle.rotor_speed_min) and np.all(w <= SC.vehicle.rotor_speed_max)


def test_rate_gains_derived_in_the_parameters_follow_the_vehicle_and_its_gains():
    f = Fleet([SC])
    v = replace(SC.vehicle, inertia=(0.03, 0.05, 0.07), arm_length=0.31)
    f.set_params(0, replace(SC, vehicle=v, inner=replace(SC.inner, kp_rate=7.5)))
    p = f.P[0]
    # the inner loop once computed Ix / l * kp_rate at every step: the same numbers, once
    assert p[L.P_RATE_PHI] == 0.03 / 0.31 * 7.5 and p[L.P_RATE_TH] == 0.05 / 0.31 * 7.5
