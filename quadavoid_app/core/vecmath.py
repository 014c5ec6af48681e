"""Trigonometry and angle wrapping that LLVM can vectorise.

This numba build has no vector maths library: a loop that calls ``math.sin``,
``math.atan2``, ``math.hypot`` or takes a float ``%`` stays scalar, one libm
call per value. The functions here are plain arithmetic and selects (no
branches, no calls), so a loop over vehicles that uses them compiles to
packed instructions, and a single vehicle gets them inlined.

Accuracy: :func:`sincos` within an ulp of libm (Cody-Waite reduction by pi/2
in three parts, then the minimax kernels of FreeBSD's msun on [-pi/4, pi/4]),
for |x| up to about 1e5 rad; :func:`atan` within two ulps (Cephes' rational
approximation on three intervals). The single-run path and the lockstep batch
path both use them, so both compute the same numbers.

They are compiled without fast-math flags: the compensated sums in the cosine
kernel and the reduction must not be reassociated.
"""

from __future__ import annotations

import math

import numpy as np

from ._compile import jit

__all__ = ["sincos", "atan", "wrap_angle"]

PI = math.pi
TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
QUARTER_PI = 0.25 * math.pi

# pi/2 in three pieces of 33 bits or less, so that n * piece is exact for |n| < 2^20
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_2T = 2.02226624879595063154e-21

# sin(r) = r + r^3 (S1 + r^2 S2 + ...) on |r| <= pi/4 (msun k_sin.c)
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
# cos(r) = 1 - r^2/2 + r^4 (C1 + r^2 C2 + ...) on |r| <= pi/4 (msun k_cos.c)
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11

# atan(x) = x + x^3 P(x^2)/Q(x^2) on |x| <= 0.66 (Cephes atan.c)
_T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - HALF_PI
_P0 = -8.750608600031904122785e-01
_P1 = -1.615753718733365076637e01
_P2 = -7.500855792314704667340e01
_P3 = -1.228866684490136173410e02
_P4 = -6.485021904942025371773e01
_Q0 = 2.485846490142306297962e01
_Q1 = 1.650270098316988542046e02
_Q2 = 4.328810604912902668951e02
_Q3 = 4.853903996359136964868e02
_Q4 = 1.945506571482613964425e02


@jit
def sincos(x):
    """(sin x, cos x) for x in [rad], |x| < 1e5."""
    n = np.floor(x * _TWO_OVER_PI + 0.5)
    r = x - n * _PIO2_1
    r = r - n * _PIO2_2
    r = r - n * _PIO2_2T
    z = r * r
    s = r + z * r * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    w = z * z
    q = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    one_minus = 1.0 - hz
    c = one_minus + (((1.0 - one_minus) - hz) + z * q)
    # quadrant n mod 4: (sin, cos) = (s, c), (c, -s), (-s, -c), (-c, s)
    quadrant = n - 4.0 * np.floor(0.25 * n)
    odd = (quadrant == 1.0) | (quadrant == 3.0)
    sin_x = c if odd else s
    cos_x = s if odd else c
    sin_x = -sin_x if quadrant >= 2.0 else sin_x
    cos_x = -cos_x if (quadrant == 1.0) | (quadrant == 2.0) else cos_x
    return sin_x, cos_x


@jit
def atan(x):
    """Arc tangent of x in [rad], in (-pi/2, pi/2)."""
    a = abs(x)
    big = a > _T3P8
    mid = a > 0.66
    # the reduced argument -1/a, (a - 1)/(a + 1) or a (= a/1, exactly) as one division of
    # selected operands: selects, not a branch, and one division where each of the
    # reductions computed and one kept took two (the division is the slow part here)
    r = (-1.0 if big else (a - 1.0 if mid else a)) / (a if big else (a + 1.0 if mid else 1.0))
    base = HALF_PI if big else (QUARTER_PI if mid else 0.0)
    extra = _MOREBITS if big else (0.5 * _MOREBITS if mid else 0.0)
    z = r * r
    p = ((((_P0 * z + _P1) * z + _P2) * z + _P3) * z + _P4)
    q = (((((z + _Q0) * z + _Q1) * z + _Q2) * z + _Q3) * z + _Q4)
    y = base + ((r * (z * p / q) + r) + extra)
    return -y if x < 0.0 else y


@jit
def wrap_angle(a):
    """Angle ``a`` wrapped to (-pi, pi] in [rad], without a branch or a libm call.

    Equal to ``(a + pi) % (2 pi) - pi`` (with 0 mapped to 2 pi first) for
    |a| below a few turns, the range the inner loop sees.
    """
    r = a + PI
    r = r - TWO_PI * np.floor(r / TWO_PI)
    r = TWO_PI if r <= 0.0 else r
    return r - PI
