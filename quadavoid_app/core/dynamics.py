"""The rigid-body dynamics of eq. 1 and its Runge-Kutta integration.

The state is a tuple of 12 floats in the order of :mod:`.layout` (``X_X`` ..
``X_DPSI``), so a step lives in registers: no array is read or written
inside, and the same code serves one vehicle (:mod:`.kernel`) and a loop over
the lanes of a block (:mod:`.lockstep`), where LLVM vectorises it.
"""

from __future__ import annotations

import math

from ._compile import jit
from .layout import (
    CF_WX,
    CF_WY,
    CF_WZ,
    P_A_PHI,
    P_A_PSI,
    P_A_TH,
    P_AIRX,
    P_AIRY,
    P_AIRZ,
    P_G,
    P_G_PHI,
    P_G_TH,
    P_INV_M,
    P_U_PHI,
    P_U_PSI,
    P_U_TH,
    P_WIND,
    X_DPHI,
    X_DPSI,
    X_DTHETA,
    X_PHI,
    X_PSI,
    X_THETA,
    X_VX,
    X_VY,
    X_VZ,
)

__all__ = ["body_params", "air_params", "STILL_AIR", "drag", "deriv", "rotate", "rk4"]

STILL_AIR = (False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
""":func:`air_params` of a vehicle without wind."""


@jit(contract=True)
def body_params(PA, p0, stride):
    """The constants eq. 1 needs, read from parameter storage ``PA[p0 + stride * P_k]``.

    Returns (1/m [1/kg], g [m/s^2], (Iy - Iz)/Ix, Jr/Ix, l/Ix, (Iz - Ix)/Iy,
    Jr/Iy, l/Iy, (Ix - Iy)/Iz, 1/Iz): precomputed per vehicle so that the
    integrator never divides.
    """
    return (PA[p0 + stride * P_INV_M], PA[p0 + stride * P_G],
            PA[p0 + stride * P_A_PHI], PA[p0 + stride * P_G_PHI], PA[p0 + stride * P_U_PHI],
            PA[p0 + stride * P_A_TH], PA[p0 + stride * P_G_TH], PA[p0 + stride * P_U_TH],
            PA[p0 + stride * P_A_PSI], PA[p0 + stride * P_U_PSI])


@jit(contract=True)
def air_params(PA, p0, CA, c0, stride):
    """The airframe's drag in the wind (core/wind.py), from parameter storage ``PA`` and
    controller storage ``CA`` (as :func:`body_params` reads them): (wind set, c_x / m,
    c_y / m, c_z / m [1/m], the wind (w_x, w_y, w_z) [m/s] held over the step)."""
    return (PA[p0 + stride * P_WIND] != 0.0, PA[p0 + stride * P_AIRX], PA[p0 + stride * P_AIRY],
            PA[p0 + stride * P_AIRZ], CA[c0 + stride * CF_WX], CA[c0 + stride * CF_WY],
            CA[c0 + stride * CF_WZ])


@jit
def _less(v, k, q, r, windy):
    """v - k q r where ``windy``, else v itself (not contracted: an FMA would round v's
    own terms differently even where nothing is taken off)."""
    return v - k * q * r if windy else v


@jit(contract=True)
def drag(s, air, dt):
    """The state ``s`` after the airframe's drag over a step of dt [s] (:func:`air_params`):
    each velocity component less dt c_k / m |v_a| v_a,k, v_a the velocity relative to the
    wind, at the step's end (an operator split after the Runge-Kutta step of eq. 1: the
    drag's time scale, m / (2 c |v_a|), is seconds, a thousand steps). Without wind, ``s``
    itself: eq. 1 as the paper has it, every number the same."""
    windy, kx, ky, kz, wx, wy, wz = air
    rx = s[X_VX] - wx
    ry = s[X_VY] - wy
    rz = s[X_VZ] - wz
    q = math.sqrt(rx * rx + ry * ry + rz * rz)
    return (s[0], s[1], s[2], _less(s[3], dt * kx, q, rx, windy), _less(s[4], dt * ky, q, ry, windy),
            _less(s[5], dt * kz, q, rz, windy), s[6], s[7], s[8], s[9], s[10], s[11])


@jit(contract=True)
def deriv(s, c_phi, s_phi, c_th, s_th, c_psi, s_psi, u1, u2, u3, u4, om, body):
    """Time derivative of the 12-state ``s`` (eq. 1), inputs held (zero-order hold).

    Args:
        s: The state (12 floats, :mod:`.layout` order).
        c_phi, s_phi, c_th, s_th, c_psi, s_psi: cos and sin of its Euler angles.
        u1, u2, u3, u4: Thrust [N], roll and pitch torques [N m] over l, yaw torque [N m].
        om: Residual rotor speed Omega [rad/s] (gyroscopic term).
        body: :func:`body_params`.
    """
    inv_m, g, a_phi, g_phi, u_phi, a_th, g_th, u_th, a_psi, u_psi = body
    dphi = s[X_DPHI]
    dth = s[X_DTHETA]
    dpsi = s[X_DPSI]
    f = u1 * inv_m
    return (
        s[X_VX],
        s[X_VY],
        s[X_VZ],
        (c_phi * s_th * c_psi + s_phi * s_psi) * f,
        (c_phi * s_th * s_psi - s_phi * c_psi) * f,
        -g + c_phi * c_th * f,
        dphi,
        dth,
        dpsi,
        dth * dpsi * a_phi - g_phi * dth * om + u_phi * u2,
        dphi * dpsi * a_th + g_th * dphi * om + u_th * u3,
        dphi * dth * a_psi + u_psi * u4,
    )


@jit(contract=True)
def rotate(c0, s0, d):
    """(cos, sin) of a + d from (cos a, sin a), for the small step d [rad] of a
    Runge-Kutta stage (dt times a rate: a milliradian or so). The series is exact
    to rounding for |d| < 0.05 (error below d^8/40320) and spares three quarters
    of the integrator's trigonometry."""
    d2 = d * d
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)))
    sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0))))
    return c0 * cd - s0 * sd, s0 * cd + c0 * sd


@jit(contract=True)
def _stage(s, h, k):
    """s + h k, term by term."""
    return (s[0] + h * k[0], s[1] + h * k[1], s[2] + h * k[2], s[3] + h * k[3],
            s[4] + h * k[4], s[5] + h * k[5], s[6] + h * k[6], s[7] + h * k[7],
            s[8] + h * k[8], s[9] + h * k[9], s[10] + h * k[10], s[11] + h * k[11])


@jit(contract=True)
def _combine(s, sixth, k0, k1, k2, k3):
    """s + dt/6 (k0 + 2 k1 + 2 k2 + k3), term by term."""
    return (
        s[0] + sixth * (k0[0] + 2.0 * k1[0] + 2.0 * k2[0] + k3[0]),
        s[1] + sixth * (k0[1] + 2.0 * k1[1] + 2.0 * k2[1] + k3[1]),
        s[2] + sixth * (k0[2] + 2.0 * k1[2] + 2.0 * k2[2] + k3[2]),
        s[3] + sixth * (k0[3] + 2.0 * k1[3] + 2.0 * k2[3] + k3[3]),
        s[4] + sixth * (k0[4] + 2.0 * k1[4] + 2.0 * k2[4] + k3[4]),
        s[5] + sixth * (k0[5] + 2.0 * k1[5] + 2.0 * k2[5] + k3[5]),
        s[6] + sixth * (k0[6] + 2.0 * k1[6] + 2.0 * k2[6] + k3[6]),
        s[7] + sixth * (k0[7] + 2.0 * k1[7] + 2.0 * k2[7] + k3[7]),
        s[8] + sixth * (k0[8] + 2.0 * k1[8] + 2.0 * k2[8] + k3[8]),
        s[9] + sixth * (k0[9] + 2.0 * k1[9] + 2.0 * k2[9] + k3[9]),
        s[10] + sixth * (k0[10] + 2.0 * k1[10] + 2.0 * k2[10] + k3[10]),
        s[11] + sixth * (k0[11] + 2.0 * k1[11] + 2.0 * k2[11] + k3[11]),
    )


@jit(contract=True)
def rk4(s, c_phi, s_phi, c_th, s_th, c_psi, s_psi, u1, u2, u3, u4, om, body, dt):
    """One classical Runge-Kutta step of eq. 1 of length dt [s]; returns the new state.

    RK4 because eq. 1 is smooth and non-stiff at 1 kHz and the inputs are held
    over the step: fourth order keeps the integration error orders of magnitude
    below the controller's own effects for four derivative evaluations, where
    an adaptive or implicit method would buy nothing. The trigonometry of the
    stages comes from :func:`rotate`, the step's own from the caller.
    """
    h = 0.5 * dt
    k0 = deriv(s, c_phi, s_phi, c_th, s_th, c_psi, s_psi, u1, u2, u3, u4, om, body)
    t1 = _stage(s, h, k0)
    cp, sp = rotate(c_phi, s_phi, h * k0[X_PHI])
    ct, st = rotate(c_th, s_th, h * k0[X_THETA])
    cs, ss = rotate(c_psi, s_psi, h * k0[X_PSI])
    k1 = deriv(t1, cp, sp, ct, st, cs, ss, u1, u2, u3, u4, om, body)
    t2 = _stage(s, h, k1)
    cp, sp = rotate(c_phi, s_phi, h * k1[X_PHI])
    ct, st = rotate(c_th, s_th, h * k1[X_THETA])
    cs, ss = rotate(c_psi, s_psi, h * k1[X_PSI])
    k2 = deriv(t2, cp, sp, ct, st, cs, ss, u1, u2, u3, u4, om, body)
    t3 = _stage(s, dt, k2)
    cp, sp = rotate(c_phi, s_phi, dt * k2[X_PHI])
    ct, st = rotate(c_th, s_th, dt * k2[X_THETA])
    cs, ss = rotate(c_psi, s_psi, dt * k2[X_PSI])
    k3 = deriv(t3, cp, sp, ct, st, cs, ss, u1, u2, u3, u4, om, body)
    return _combine(s, dt * (1.0 / 6.0), k0, k1, k2, k3)
