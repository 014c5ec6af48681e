"""Guidance laws: the set point of one update, given the mode the machine chose.

Every law has the signature of :func:`thanh2018`::

    law(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups, d_t,
        scratch_f, scratch_i) -> (v_cmd, omega, along_heading, vx_sp, vy_sp)

with ``v_cmd`` the speed set point [m/s] and ``omega`` the heading-rate set
point [rad/s]. When ``along_heading`` is true the velocity set point is laid
along the heading at ``v_cmd`` (after shaping); otherwise (vx_sp, vy_sp)
[m/s] is the velocity set point itself. :func:`law` picks the law by its
number (``LAW_*``); the limits and the barrier of :mod:`.shaping` apply to
whatever a law returns.
"""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import segment_blocked, wrap
from ..layout import (
    MODE_ARRIVED,
    MODE_AVOID,
    MODE_COAST,
    OB_X,
    OB_Y,
    OF_DT,
    OF_R,
    OI_SIDE_MEM,
    P_ARRR,
    P_DACT,
    P_GUARD,
    P_K1,
    P_K2,
    P_KPHEAD,
    P_KPPOS,
    P_MARGIN,
    P_V0,
    SIDE_LEFT,
    SIDE_RIGHT,
)
from .perceive import SF_ALPHA, SF_GMIN_DT, SF_HALF, SF_LOWER, SF_UPPER, SI_ACTIVE, SI_GROUP

__all__ = ["LAW_THANH2018", "gain_law", "thanh2018", "law"]

LAW_THANH2018 = 0
"""The paper's law: eqs. 11-25 in avoidance, 43-49 on the approach."""


@jit
def gain_law(e, dt, beta, k1, k2):
    """The Lyapunov guidance law (eqs. 24-25).

    Returns (v [m/s], omega [rad/s]): v = k1 Dt cos(beta), omega = k1 sin(e) + k2 e,
    which gives V' = -k2 e^2 for V = e^2 / 2 under eq. 22.
    """
    return k1 * dt * math.cos(beta), k1 * math.sin(e) + k2 * e


@jit
def thanh2018(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups, d_t,
              scratch_f, scratch_i):
    """The paper's law (Thanh, Phi, Hong 2018) with the closures of SPEC 3."""
    alpha_j = scratch_f[SF_ALPHA]
    half = scratch_f[SF_HALF]
    lower = scratch_f[SF_LOWER]
    upper = scratch_f[SF_UPPER]
    gmin_dt = scratch_f[SF_GMIN_DT]
    active = scratch_i[SI_ACTIVE]
    group = scratch_i[SI_GROUP]
    v0 = P[i, P_V0]
    if mode == MODE_AVOID:
        a = alpha_j[track]
        b = half[track]
        e = side * (b + P[i, P_MARGIN]) - a  # eq. 11 with the completion margin (SPEC 3.1)
        v_cmd, omega = gain_law(e, OF[i, track, OF_DT], b, P[i, P_K1], P[i, P_K2])
        return v_cmd, omega, True, 0.0, 0.0
    if mode == MODE_COAST:
        return v0, 0.0, True, 0.0, 0.0

    # target approach (eqs. 43-49), avoidance armed
    tx = TGT[i, 0]
    ty = TGT[i, 1]
    blocked = False
    for j in range(m):
        if active[j] != 0 and segment_blocked(px, py, tx, ty, OBS[i, j, OB_X],
                                              OBS[i, j, OB_Y], OF[i, j, OF_R]):
            blocked = True
    psi_t = math.atan2(ty - py, tx - px)
    if not blocked or mode == MODE_ARRIVED:
        # area 2: straight line, position P-controller, speed v0 shrinking within stop_radius
        s = min(v0, P[i, P_KPPOS] * d_t)
        if d_t > 1e-9:
            vx = s * (tx - px) / d_t
            vy = s * (ty - py) / d_t
        else:
            vx = 0.0
            vy = 0.0
        # the body turns to face T with the heading P-controller of eq. 43
        omega = 0.0
        if d_t > P[i, P_ARRR] + 0.25:
            omega = P[i, P_KPHEAD] * wrap(psi_t - psi_m)
        return s, omega, False, vx, vy
    # area 1: constant speed, heading P-controller (eq. 43), the target bearing
    # pushed out of any armed cone it lies in (the guard of SPEC 3.2)
    rel_t = wrap(psi_t - psi_m)
    for g in range(n_groups):
        if gmin_dt[g] <= P[i, P_DACT] and lower[g] < rel_t < upper[g]:
            gside = 0
            for j in range(m):
                if group[j] == g and OI[i, j, OI_SIDE_MEM] != 0:
                    gside = OI[i, j, OI_SIDE_MEM]
            if gside == 0:
                gside = SIDE_LEFT if upper[g] - rel_t <= rel_t - lower[g] else SIDE_RIGHT
            if gside == SIDE_LEFT:
                rel_t = upper[g] + P[i, P_GUARD]
            else:
                rel_t = lower[g] - P[i, P_GUARD]
    return v0, P[i, P_KPHEAD] * wrap(rel_t), True, 0.0, 0.0


@jit
def law(kind, X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups, d_t,
        scratch_f, scratch_i):
    """The set point of law ``kind`` (``LAW_*``); see the module's docstring."""
    # one branch per law; numba compiles the calls inline, with no indirection
    return thanh2018(X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side, n_groups,
                     d_t, scratch_f, scratch_i)
