"""Set-point shaping: heading-rate and speed limits, the acceleration limit, the
radial-speed barrier and the acceleration feedforward to the velocity loop."""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import wrap
from ..layout import (
    CF_AFFX,
    CF_AFFY,
    CF_OMEGA,
    CF_PSI_CMD,
    CF_SPEED_CMD,
    CF_VSPX,
    CF_VSPY,
    OF_DT,
    OF_R,
    P_BARRIER,
    P_CTRL_EVERY,
    P_DT,
    P_MAXACC,
    P_VMAX,
    P_WMAXYAW,
)
from .perceive import SF_ALPHA, SF_HALF, SI_ACTIVE

__all__ = ["FEEDFORWARD_MAX", "shape"]

# Largest acceleration feedforward from the guidance to the velocity loop [m/s^2].
FEEDFORWARD_MAX = 3.0


@jit
def shape(CF, P, OF, i, m, psi_m, v_cmd, omega, along_heading, vx_sp, vy_sp,
          scratch_f, scratch_i):
    """Limit a law's set point (see :mod:`.laws`) and hand it to the inner loop
    (CF_PSI_CMD, CF_OMEGA, CF_VSPX/Y, CF_SPEED_CMD, CF_AFFX/Y)."""
    alpha_j = scratch_f[SF_ALPHA]
    half = scratch_f[SF_HALF]
    active = scratch_i[SI_ACTIVE]
    ctrl_dt = P[i, P_DT] * P[i, P_CTRL_EVERY]
    vsp_x0 = CF[i, CF_VSPX]
    vsp_y0 = CF[i, CF_VSPY]
    w_max = P[i, P_WMAXYAW]
    omega = min(w_max, max(-w_max, omega))
    CF[i, CF_PSI_CMD] = wrap(CF[i, CF_PSI_CMD] + omega * ctrl_dt)
    if along_heading:
        v_cmd = min(P[i, P_VMAX], max(0.0, v_cmd))
        # radial-speed barrier: while the heading is inside a detected sphere's cone
        # (flying straight on would hit it), the speed towards it is at most
        # barrier_rate x clearance, so the clearance can only shrink exponentially
        for j in range(m):
            ca = math.cos(alpha_j[j])
            if active[j] != 0 and ca > 1e-9 and abs(alpha_j[j]) < half[j]:
                v_cmd = min(v_cmd, P[i, P_BARRIER] * max(0.0, OF[i, j, OF_DT] - OF[i, j, OF_R]) / ca)
        # speeding up is rate-limited; slowing down is not (the law's v is the safety)
        v_cmd = min(v_cmd, CF[i, CF_SPEED_CMD] + P[i, P_MAXACC] * ctrl_dt)
        if vx_sp == 0.0 and vy_sp == 0.0:  # the world frame
            vx_sp = v_cmd * math.cos(psi_m)
            vy_sp = v_cmd * math.sin(psi_m)
        else:  # a moving frame (the relative law): v_cmd along the heading within it
            vx_sp += v_cmd * math.cos(psi_m)
            vy_sp += v_cmd * math.sin(psi_m)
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
