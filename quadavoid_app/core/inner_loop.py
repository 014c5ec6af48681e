"""The 1 kHz part of a step: the cascaded inner loop, rotor mixing and one RK4 step.

:func:`physics_step` is the one implementation of that part. It reads and
writes its arrays at ``base + stride * column``: a single run passes the
fleet's row-per-vehicle arrays flattened (stride 1, :mod:`.kernel`), the
lockstep batch path passes its lane buffer, one row per variable and one
column per vehicle (stride = lanes, :mod:`.lockstep`). Inside, everything is
arithmetic, ``sqrt``, selects and the polynomials of :mod:`.vecmath`: no
branch, no libm call, no array view, so a loop over lanes vectorises.

``CF_PHYSICS_IN`` and ``CF_PHYSICS_OUT`` name the controller columns this
part reads from the guidance and the ones it writes itself.
"""

from __future__ import annotations

import math

from ._compile import jit
from .dynamics import air_params, body_params, drag, rk4
from .layout import (
    CF_AFFX,
    CF_AFFY,
    CF_IVX,
    CF_IVY,
    CF_IVZ,
    CF_OMEGA,
    CF_PATH,
    CF_PSI_CMD,
    CF_VSPX,
    CF_VSPY,
    CF_VZ_MAX,
    CF_VZ_MIN,
    CF_W1,
    CF_W2,
    CF_W3,
    CF_W4,
    CF_WX,
    CF_WY,
    CF_WZ,
    CF_ZCEIL,
    CF_ZFLOOR,
    P_B,
    P_D,
    P_DT,
    P_G,
    P_IZ,
    P_KICLIMB,
    P_KIV,
    P_KPALT,
    P_KPATT,
    P_KPCLIMB,
    P_KPV,
    P_KPYAW,
    P_KPYAWRATE,
    P_MASS,
    P_MAXCLIMB,
    P_MAXU4,
    P_RATE_PHI,
    P_RATE_TH,
    P_TAN_TILT,
    P_WMAX,
    P_WMAXYAW,
    P_WMIN,
    X_DPHI,
    X_DPSI,
    X_DTHETA,
    X_PHI,
    X_PSI,
    X_THETA,
    X_VX,
    X_VY,
    X_VZ,
    X_X,
    X_Y,
    X_Z,
)
from .vecmath import atan, sincos, wrap_angle

__all__ = ["CF_PHYSICS_IN", "CF_PHYSICS_OUT", "inner_loop", "physics_step"]

CF_PHYSICS_IN = (CF_VSPX, CF_VSPY, CF_AFFX, CF_AFFY, CF_PSI_CMD, CF_OMEGA, CF_ZFLOOR, CF_ZCEIL,
                 CF_VZ_MIN, CF_VZ_MAX, CF_WX, CF_WY, CF_WZ)
"""Set points the guidance writes and the inner loop reads (and the wind, written with them)."""
CF_PHYSICS_OUT = (CF_IVX, CF_IVY, CF_IVZ, CF_W1, CF_W2, CF_W3, CF_W4, CF_PATH)
"""Integrators, rotor speeds and path length, written by the physics step only."""


@jit(contract=True)
def _clip(x, lo, hi):
    return min(hi, max(lo, x))


@jit(contract=True)
def inner_loop(s, c_phi, c_th, c_psi, s_psi, CA, c0, PA, p0, stride, z_target, dt):
    """Cascaded PID (velocity -> attitude -> rate, altitude, yaw) and rotor mixing (eq. 2).

    Args:
        s: The state (12 floats); c_phi, c_th, c_psi, s_psi: cosines and sine of its angles.
        CA, c0: Controller storage: ``CA[c0 + stride * CF_k]``; the set points of
            ``CF_PHYSICS_IN`` are read, the integrators and rotor speeds written.
        PA, p0: Parameter storage, ``PA[p0 + stride * P_k]``.
        z_target: Target height [m].
        dt: Step [s].

    Returns:
        (U1 [N], U2 [N], U3 [N], U4 [N m], Omega [rad/s]) after the rotor speeds
        are clipped to the motors' range.
    """
    m = PA[p0 + stride * P_MASS]
    g = PA[p0 + stride * P_G]
    maxclimb = PA[p0 + stride * P_MAXCLIMB]
    kpv = PA[p0 + stride * P_KPV]
    kiv = PA[p0 + stride * P_KIV]

    # altitude: P on height -> climb rate set point, PI on climb rate; the height aimed at
    # is the target's within the guidance's vertical barrier (core/guidance/altitude.py;
    # -inf and inf, so the target's own, for a vehicle that holds its altitude)
    z_aim = _clip(z_target, CA[c0 + stride * CF_ZFLOOR], CA[c0 + stride * CF_ZCEIL])
    vz_sp = _clip(PA[p0 + stride * P_KPALT] * (z_aim - s[X_Z]), -maxclimb, maxclimb)
    # the safety layer's bounds on it (infinite but in an emergency: the same number then)
    vz_sp = _clip(vz_sp, CA[c0 + stride * CF_VZ_MIN], CA[c0 + stride * CF_VZ_MAX])
    evz = vz_sp - s[X_VZ]
    iv_z = _clip(CA[c0 + stride * CF_IVZ] + evz * dt, -2.0, 2.0)
    az = PA[p0 + stride * P_KPCLIMB] * evz + PA[p0 + stride * P_KICLIMB] * iv_z
    az = _clip(az, -0.5 * g, 0.5 * g)

    # horizontal velocity: PI -> acceleration set point, limited by the tilt
    evx = CA[c0 + stride * CF_VSPX] - s[X_VX]
    evy = CA[c0 + stride * CF_VSPY] - s[X_VY]
    iv_x = _clip(CA[c0 + stride * CF_IVX] + evx * dt, -2.0, 2.0)
    iv_y = _clip(CA[c0 + stride * CF_IVY] + evy * dt, -2.0, 2.0)
    ax = CA[c0 + stride * CF_AFFX] + kpv * evx + kiv * iv_x
    ay = CA[c0 + stride * CF_AFFY] + kpv * evy + kiv * iv_y
    a_max = (g + az) * PA[p0 + stride * P_TAN_TILT]
    a_h = math.sqrt(ax * ax + ay * ay)
    scale = a_max / a_h if a_h > a_max else 1.0
    ax *= scale
    ay *= scale

    # invert the translational part of eq. 1 for roll and pitch set points; vert >= g/2
    a_fwd = ax * c_psi + ay * s_psi
    a_left = -ax * s_psi + ay * c_psi
    vert = g + az
    phi_sp = atan(-a_left / math.sqrt(a_fwd * a_fwd + vert * vert))  # asin(-a_left / thrust)
    th_sp = atan(a_fwd / vert)

    # attitude P -> rate set point -> rate P -> torque inputs
    kpatt = PA[p0 + stride * P_KPATT]
    p_sp = kpatt * (phi_sp - s[X_PHI])
    q_sp = kpatt * (th_sp - s[X_THETA])
    u2 = PA[p0 + stride * P_RATE_PHI] * (p_sp - s[X_DPHI])  # Ix / l kp_rate (p_sp - p)
    u3 = PA[p0 + stride * P_RATE_TH] * (q_sp - s[X_DTHETA])
    w_yaw = PA[p0 + stride * P_WMAXYAW]
    r_sp = CA[c0 + stride * CF_OMEGA] + PA[p0 + stride * P_KPYAW] * wrap_angle(
        CA[c0 + stride * CF_PSI_CMD] - s[X_PSI])
    r_sp = _clip(r_sp, -w_yaw, w_yaw)
    u4_max = PA[p0 + stride * P_MAXU4]
    u4 = PA[p0 + stride * P_IZ] * PA[p0 + stride * P_KPYAWRATE] * (r_sp - s[X_DPSI])
    u4 = _clip(u4, -u4_max, u4_max)
    u1 = m * vert / max(0.5, c_phi * c_th)

    # eq. 2 inverted: squared rotor speeds, clipped to the motors' range
    b = PA[p0 + stride * P_B]
    d = PA[p0 + stride * P_D]
    A = u1 / b
    B = u2 / b
    C = u3 / b
    D = u4 / d
    wmin = PA[p0 + stride * P_WMIN]
    wmax = PA[p0 + stride * P_WMAX]
    wmin2 = wmin * wmin
    wmax2 = wmax * wmax
    s1 = _clip(0.25 * (A - D) - 0.5 * C, wmin2, wmax2)
    s3 = _clip(0.25 * (A - D) + 0.5 * C, wmin2, wmax2)
    s2 = _clip(0.25 * (A + D) - 0.5 * B, wmin2, wmax2)
    s4 = _clip(0.25 * (A + D) + 0.5 * B, wmin2, wmax2)
    w1 = math.sqrt(s1)
    w2 = math.sqrt(s2)
    w3 = math.sqrt(s3)
    w4 = math.sqrt(s4)
    CA[c0 + stride * CF_IVX] = iv_x
    CA[c0 + stride * CF_IVY] = iv_y
    CA[c0 + stride * CF_IVZ] = iv_z
    CA[c0 + stride * CF_W1] = w1
    CA[c0 + stride * CF_W2] = w2
    CA[c0 + stride * CF_W3] = w3
    CA[c0 + stride * CF_W4] = w4
    return (
        b * (s1 + s2 + s3 + s4),
        b * (s4 - s2),
        b * (s3 - s1),
        d * (s2 + s4 - s1 - s3),
        w2 + w4 - w1 - w3,
    )


@jit(contract=True)
def physics_step(XA, x0, CA, c0, PA, p0, stride, z_target):
    """One physics step of one vehicle: inner loop, then RK4 of eq. 1 with its inputs held.

    Args:
        XA, x0: State storage, ``XA[x0 + stride * X_k]``, advanced in place.
        CA, c0: Controller storage (see :func:`inner_loop`); the path length
            ``CF_PATH`` grows by the step's displacement [m].
        PA, p0: Parameter storage.
        stride: Distance between two columns of one vehicle in these arrays.
        z_target: Target height [m].
    """
    dt = PA[p0 + stride * P_DT]
    s = (XA[x0 + stride * X_X], XA[x0 + stride * X_Y], XA[x0 + stride * X_Z],
         XA[x0 + stride * X_VX], XA[x0 + stride * X_VY], XA[x0 + stride * X_VZ],
         XA[x0 + stride * X_PHI], XA[x0 + stride * X_THETA], XA[x0 + stride * X_PSI],
         XA[x0 + stride * X_DPHI], XA[x0 + stride * X_DTHETA], XA[x0 + stride * X_DPSI])
    s_phi, c_phi = sincos(s[X_PHI])
    s_th, c_th = sincos(s[X_THETA])
    s_psi, c_psi = sincos(s[X_PSI])
    u1, u2, u3, u4, om = inner_loop(s, c_phi, c_th, c_psi, s_psi, CA, c0, PA, p0, stride,
                                    z_target, dt)
    n = rk4(s, c_phi, s_phi, c_th, s_th, c_psi, s_psi, u1, u2, u3, u4, om,
            body_params(PA, p0, stride), dt)
    n = drag(n, air_params(PA, p0, CA, c0, stride), dt)
    XA[x0 + stride * X_X] = n[X_X]
    XA[x0 + stride * X_Y] = n[X_Y]
    XA[x0 + stride * X_Z] = n[X_Z]
    XA[x0 + stride * X_VX] = n[X_VX]
    XA[x0 + stride * X_VY] = n[X_VY]
    XA[x0 + stride * X_VZ] = n[X_VZ]
    XA[x0 + stride * X_PHI] = n[X_PHI]
    XA[x0 + stride * X_THETA] = n[X_THETA]
    XA[x0 + stride * X_PSI] = n[X_PSI]
    XA[x0 + stride * X_DPHI] = n[X_DPHI]
    XA[x0 + stride * X_DTHETA] = n[X_DTHETA]
    XA[x0 + stride * X_DPSI] = n[X_DPSI]
    dx = n[X_X] - s[X_X]
    dy = n[X_Y] - s[X_Y]
    dz = n[X_Z] - s[X_Z]
    CA[c0 + stride * CF_PATH] += math.sqrt(dx * dx + dy * dy + dz * dz)
