"""The branch-free trigonometry of the physics step against libm."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from quadavoid_app.core.geometry import wrap
from quadavoid_app.core.vecmath import atan, sincos, wrap_angle


def ulps(a, b):
    return abs(a - b) / np.spacing(max(abs(b), 1e-300))


def test_sincos_within_an_ulp_of_libm():
    rng = np.random.default_rng(7)
    xs = np.concatenate([
        rng.uniform(-0.1, 0.1, 4000),
        rng.uniform(-4.0, 4.0, 4000),
        rng.uniform(-1e4, 1e4, 2000),
        # quadrant edges, where the reduction and the choice of kernel meet
        np.outer(np.arange(-8, 9), [math.pi / 4]).ravel() + rng.uniform(-1e-9, 1e-9, 17),
        [0.0, -0.0, 1e-300, math.pi, -math.pi, math.pi / 2],
    ])
    worst = 0.0
    for x in xs:
        s, c = sincos(float(x))
        # an absolute floor near the zeros of sin and cos, where an ulp of the result is tiny
        worst = max(worst, min(ulps(s, math.sin(x)), abs(s - math.sin(x)) / 2.3e-16),
                    min(ulps(c, math.cos(x)), abs(c - math.cos(x)) / 2.3e-16))
    assert worst <= 1.0


@given(st.floats(-1e3, 1e3))
def test_sincos_is_a_point_on_the_unit_circle(x):
    s, c = sincos(x)
    assert abs(s * s + c * c - 1.0) < 4e-16


def test_atan_within_two_ulps_of_libm():
    rng = np.random.default_rng(8)
    xs = np.concatenate([rng.uniform(-1, 1, 4000), rng.uniform(-50, 50, 2000),
                         [0.66, -0.66, 2.414213562373095, 1e-300, 1e300, 0.0]])
    assert max(ulps(atan(float(x)), math.atan(x)) for x in xs) <= 2.0


@given(st.floats(-20.0, 20.0))
def test_wrap_angle_equals_the_modulo_wrap(a):
    assert abs(wrap_angle(a) - wrap(a)) <= 4e-15
    assert -math.pi < wrap_angle(a) <= math.pi
