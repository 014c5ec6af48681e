"""Set-point shaping: heading-rate and speed limits, the acceleration limit, the
radial-speed barrier and the acceleration feedforward to the velocity loop."""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import wrap
from ..layout import (
    CF_AFFX,
    CF_AFFY,
    CF_CLEAR,
    CF_OMEGA,
    CF_PSI_CMD,
    CF_SPEED_CMD,
    CF_VSPX,
    CF_VSPY,
    OF_DT,
    OF_PSI_MO,
    OF_R,
    P_BARRIER,
    P_CTRL_EVERY,
    P_DT,
    P_MAXACC,
    P_VMAX,
    P_WMAXYAW,
)
from .perceive import SF_ALPHA, SF_ALPHA_C, SF_HALF, SI_ACTIVE

__all__ = ["FEEDFORWARD_MAX", "YAW_CLEARANCE", "shape"]

# Largest acceleration feedforward from the guidance to the velocity loop [m/s^2].
FEEDFORWARD_MAX = 3.0
# Below this clearance the yaw rate of a velocity set point shrinks in proportion [m].
YAW_CLEARANCE = 0.5


@jit
def shape(CF, P, OF, i, m, psi_m, moving, edge_tracking, v_cmd, omega, along_heading,
          vx_sp, vy_sp, scratch_f, scratch_i):
    """Limit a law's set point (see :mod:`.laws`) and hand it to the inner loop
    (CF_PSI_CMD, CF_OMEGA, CF_VSPX/Y, CF_SPEED_CMD, CF_AFFX/Y).

    The same limits hold for every mode and every law: the heading rate within
    omega_max, the speed within v_max and rising at most max_accel, and the
    radial-speed barrier: the set point's speed towards a detected sphere is at
    most barrier_rate x clearance, so the clearance can only shrink
    exponentially. It holds towards every detected sphere the set point closes
    on (the heading's or the course's alpha within 90 deg), except while
    ``edge_tracking`` (the paper's avoid and coast, which fly just outside a
    cone's edge at the speed of eq. 24): then towards each sphere the heading
    or the course (while moving) runs into.
    """
    alpha_j = scratch_f[SF_ALPHA]
    alpha_c = scratch_f[SF_ALPHA_C]
    half = scratch_f[SF_HALF]
    active = scratch_i[SI_ACTIVE]
    ctrl_dt = P[i, P_DT] * P[i, P_CTRL_EVERY]
    lam = P[i, P_BARRIER]
    vsp_x0 = CF[i, CF_VSPX]
    vsp_y0 = CF[i, CF_VSPY]
    w_max = P[i, P_WMAXYAW]
    if not along_heading:
        # a velocity set point moves the vehicle whatever the body's yaw; turning the
        # body fast tilts the thrust sideways through the attitude loop's lag, which
        # next to a sphere is enough to touch it: the yaw rate shrinks with clearance
        w_max *= min(1.0, max(0.0, CF[i, CF_CLEAR]) / YAW_CLEARANCE)
    omega = min(w_max, max(-w_max, omega))
    CF[i, CF_PSI_CMD] = wrap(CF[i, CF_PSI_CMD] + omega * ctrl_dt)
    # speeding up is rate-limited; slowing down is not (the law's v is the safety)
    v_rise = CF[i, CF_SPEED_CMD] + P[i, P_MAXACC] * ctrl_dt
    if along_heading:
        v_cmd = min(P[i, P_VMAX], max(0.0, v_cmd), v_rise)
        for j in range(m):
            if active[j] == 0:
                continue
            if edge_tracking:
                # towards a sphere the heading or the course would run into
                ca = 0.0
                if abs(alpha_j[j]) < half[j]:
                    ca = math.cos(alpha_j[j])
                if moving and abs(alpha_c[j]) < half[j]:
                    ca = max(ca, math.cos(alpha_c[j]))
            else:
                # towards any sphere the heading or the course closes on
                ca = math.cos(alpha_j[j])
                if moving:
                    ca = max(ca, math.cos(alpha_c[j]))
            limit = lam * max(0.0, OF[i, j, OF_DT] - OF[i, j, OF_R])
            if ca > 1e-9 and v_cmd * ca > limit:
                v_cmd = limit / ca
        # (vx_sp, vy_sp) is the velocity of the frame the law flies in: zero (the
        # world) or, for the relative law, the tracked obstacle's
        vx_sp += v_cmd * math.cos(psi_m)
        vy_sp += v_cmd * math.sin(psi_m)
    else:
        s = math.hypot(vx_sp, vy_sp)
        if s > P[i, P_VMAX]:
            vx_sp *= P[i, P_VMAX] / s
            vy_sp *= P[i, P_VMAX] / s
            s = P[i, P_VMAX]
        # the set point moves by at most max_accel: it may shrink along itself at once
        # (stopping on T), but turning or speeding up is rate-limited, so a course
        # reversal next to a sphere is flown as a gentle deceleration, not a jump
        s0 = math.hypot(vsp_x0, vsp_y0)
        k = min(1.0, s / s0) if s0 > 1e-9 else 0.0
        dx = vx_sp - k * vsp_x0
        dy = vy_sp - k * vsp_y0
        dv = math.hypot(dx, dy)
        dv_max = P[i, P_MAXACC] * ctrl_dt
        if dv > dv_max:
            dx *= dv_max / dv
            dy *= dv_max / dv
        vx_sp = k * vsp_x0 + dx
        vy_sp = k * vsp_y0 + dy
        for j in range(m):
            if active[j] == 0:
                continue
            # the set point keeps its motion along the sphere, loses what goes towards it
            limit = lam * max(0.0, OF[i, j, OF_DT] - OF[i, j, OF_R])
            nx = math.cos(OF[i, j, OF_PSI_MO])
            ny = math.sin(OF[i, j, OF_PSI_MO])
            radial = vx_sp * nx + vy_sp * ny
            if radial > limit:
                vx_sp -= (radial - limit) * nx
                vy_sp -= (radial - limit) * ny
        v_cmd = math.hypot(vx_sp, vy_sp)
    CF[i, CF_VSPX] = vx_sp
    CF[i, CF_VSPY] = vy_sp
    CF[i, CF_OMEGA] = omega
    CF[i, CF_SPEED_CMD] = v_cmd
    # acceleration feedforward: the set point's rate of change, bounded, so the velocity
    # loop follows the guidance's turns and slow-downs without lag
    ax_ff = (vx_sp - vsp_x0) / ctrl_dt
    ay_ff = (vy_sp - vsp_y0) / ctrl_dt
    a_ff = math.hypot(ax_ff, ay_ff)
    if a_ff > FEEDFORWARD_MAX:
        ax_ff *= FEEDFORWARD_MAX / a_ff
        ay_ff *= FEEDFORWARD_MAX / a_ff
    CF[i, CF_AFFX] = ax_ff
    CF[i, CF_AFFY] = ay_ff
