"""The mode machine: cruise, avoid, coast, approach, arrived (docs/method.md, modes), and follow.

Avoid follows one group's edge member on a side kept for the whole avoidance;
coast holds the heading until the obstacle is behind (definition 5); activation
is armed in every mode but avoid (docs/method.md, departure 2).
"""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import choose_side
from ..layout import (
    CI_COMPLETED,
    CI_MODE,
    CI_SIDE,
    CI_TRACK,
    EVT_ACTIVATE,
    EVT_COMPLETE,
    EVT_LEAVE_CONE,
    MODE_APPROACH,
    MODE_ARRIVED,
    MODE_AVOID,
    MODE_COAST,
    MODE_CRUISE,
    MODE_FOLLOW,
    MOTION_STATIC,
    OB_MOTION,
    OF_DT,
    OF_PSI_MO,
    OF_R,
    OI_CLEARED,
    OI_SIDE_MEM,
    P_BARRIER,
    P_ESCAPE,
    P_MARGIN,
    SIDE_LEFT,
    SIDE_RIGHT,
)
from .escape import follow_mode
from .events import event
from .laws import line_blocked
from .monitor import check_arrival
from .perceive import SF_ALPHA, SF_HALF, SI_ACTIVE, SI_GROUP, SI_LEFT, SI_RIGHT

__all__ = ["decide"]


@jit
def _at_rest(OBS, i, m, g, scratch_i):
    """True if every member of group g is at rest."""
    for j in range(m):
        if scratch_i[SI_GROUP, j] == g and OBS[i, j, OB_MOTION] != MOTION_STATIC:
            return False
    return True


@jit
def _line_open_past(P, TGT, OBS, OF, i, m, g, track, px, py, vx, vy, scratch_i):
    """True if avoid or coast may hand over to the approach before the paper's law would:
    the straight line from (px, py) [m] to T is open, the tracked obstacle and its group g
    are at rest, and the velocity (vx, vy) [m/s] closes on none of them faster than the
    barrier's lam times the clearance (shaping), so that the approach's set point, which
    the barrier shapes, takes over safely (a coast passing a sphere fast at a hair's
    clearance keeps its straight line until the sphere is behind). The paper's avoid
    and coast can stall beside a sphere with that line open (docs/method.md, departure 15)."""
    lam = P[i, P_BARRIER]
    for j in range(m):
        if j != track and (g < 0 or scratch_i[SI_GROUP, j] != g):
            continue
        if OBS[i, j, OB_MOTION] != MOTION_STATIC:
            return False
        v_r = vx * math.cos(OF[i, j, OF_PSI_MO]) + vy * math.sin(OF[i, j, OF_PSI_MO])
        if v_r > lam * (OF[i, j, OF_DT] - OF[i, j, OF_R]):
            return False
    return not line_blocked(TGT, OBS, OF, i, m, px, py, scratch_i)


@jit
def decide(CF, CI, P, TGT, OBS, OI, OF, EV, i, t, m, px, py, psi_m, threat, n_groups, d_t,
           vx, vy, scratch_f, scratch_i):
    """The mode after this update, from the perception in the scratch rows.

    Args:
        m: Number of obstacles.
        px, py, psi_m: Position [m] and heading [rad].
        threat: Group whose merged cone holds the heading within D_active, or -1.
        d_t: Distance to T in [m]: the larger of the planar distance and the altitude error.
        vx, vy: Horizontal velocity in [m/s].

    Returns:
        (mode, tracked obstacle or -1, side +1 left / -1 right).
    """
    margin = P[i, P_MARGIN]
    mode = CI[i, CI_MODE]
    track = CI[i, CI_TRACK]
    side = CI[i, CI_SIDE]

    # the escape beyond the paper (escape.py): engaged where the law would be stuck
    escape_on = P[i, P_ESCAPE] != 0.0
    if mode == MODE_FOLLOW or (escape_on and mode != MODE_ARRIVED):
        mode, side, following = follow_mode(CF, CI, P, TGT, OBS, OI, OF, EV, i, t, m, mode,
                                            px, py, psi_m, d_t, n_groups, side, escape_on,
                                            scratch_f, scratch_i)
        if following:
            return mode, -1, side

    # avoid: keep the side, follow the group's edge member
    if mode == MODE_AVOID:
        if track < 0 or track >= m or scratch_i[SI_GROUP, track] < 0:
            mode = MODE_APPROACH if CI[i, CI_COMPLETED] != 0 else MODE_CRUISE
            track = -1
        else:
            g = scratch_i[SI_GROUP, track]
            track = scratch_i[SI_LEFT, g] if side == SIDE_LEFT else scratch_i[SI_RIGHT, g]
            a = scratch_f[SF_ALPHA, track]
            b = scratch_f[SF_HALF, track]
            # alpha has left the cone once it passes beta by half the margin, so that
            # the inner loop's jitter at the edge cannot toggle avoid and coast
            b_exit = b + 0.5 * margin
            if (side == SIDE_LEFT and a > b_exit) or (side == SIDE_RIGHT and a < -b_exit):
                event(EV, CI, i, t, EVT_LEAVE_CONE, track, a, side)
                mode = MODE_COAST
            elif _line_open_past(P, TGT, OBS, OF, i, m, g, track, px, py, vx, vy, scratch_i):
                mode = MODE_COAST  # and complete at once, below

    # coast: heading held until the obstacle is behind (definition 5), or until the
    # straight line to T is open past obstacles at rest (see _line_open_past)
    if mode == MODE_COAST:
        if track < 0 or track >= m:
            mode = MODE_APPROACH
            track = -1
        elif (math.cos(scratch_f[SF_ALPHA, track]) < 0.0 or scratch_i[SI_ACTIVE, track] == 0
              or _line_open_past(P, TGT, OBS, OF, i, m, scratch_i[SI_GROUP, track], track,
                                 px, py, vx, vy, scratch_i)):
            event(EV, CI, i, t, EVT_COMPLETE, track, scratch_f[SF_ALPHA, track], side)
            g = scratch_i[SI_GROUP, track]
            for j in range(m):
                if (g >= 0 and scratch_i[SI_GROUP, j] == g) or j == track:
                    OI[i, j, OI_CLEARED] = 1
            CI[i, CI_COMPLETED] = 1
            mode = MODE_APPROACH
            track = -1

    # activation, armed in every mode but avoid (docs/method.md, departure 2)
    # (a coast that has just left this group's cone is not re-armed by it: its course
    # lags the heading out of the cone for a moment, and would toggle avoid and coast)
    coasting_past = mode == MODE_COAST and track >= 0 and scratch_i[SI_GROUP, track] == threat
    # (nor is an approach whose straight line to T is open by a group at rest: the law
    # flies that line, whatever cone the heading or the course crosses as they turn to it)
    if (threat >= 0 and (mode == MODE_APPROACH or mode == MODE_CRUISE)
            and _at_rest(OBS, i, m, threat, scratch_i)
            and not line_blocked(TGT, OBS, OF, i, m, px, py, scratch_i)):
        threat = -1
    if mode != MODE_AVOID and threat >= 0 and not coasting_past:
        # side hysteresis: a side remembered for any member wins (docs/method.md, departure 3)
        side = 0
        best = math.inf
        for j in range(m):
            if (scratch_i[SI_GROUP, j] == threat and OI[i, j, OI_SIDE_MEM] != 0
                    and OF[i, j, OF_DT] < best):
                side = OI[i, j, OI_SIDE_MEM]
                best = OF[i, j, OF_DT]
        if side == 0:
            side = choose_side(scratch_f, scratch_i, m, threat)
        for j in range(m):
            if scratch_i[SI_GROUP, j] == threat:
                OI[i, j, OI_SIDE_MEM] = side
                OI[i, j, OI_CLEARED] = 0
        track = scratch_i[SI_LEFT, threat] if side == SIDE_LEFT else scratch_i[SI_RIGHT, threat]
        event(EV, CI, i, t, EVT_ACTIVATE, track, OF[i, track, OF_DT], side)
        mode = MODE_AVOID

    if mode != MODE_AVOID and mode != MODE_COAST:
        mode = check_arrival(CF, CI, P, EV, i, t, mode, d_t, vx, vy)
    return mode, track, side
