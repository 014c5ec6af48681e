"""Beyond the paper: the escape from a local minimum by following the boundary.

The paper's law is local: in a U of overlapping spheres, or behind a wall
wider than the sensor's view, it turns back and forth without getting closer
to T, and a run ends ``stuck``. With ``controller.escape = "follow"`` the mode
machine engages :func:`follow` where that would happen (no progress and
revisiting for 3/4 of the stuck window): the vehicle follows the boundary of
the nearest detected sphere at ``follow_clearance``, on one side for the whole
escape, Bug-style (Lumelsky and Stepanov, 1987), and hands back to the paper's
law once T is closer than it has ever been and its bearing is outside every
armed cone. Each hand-back is strictly closer to T than the last, so the
escape cannot return to a minimum it has left.
"""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import in_arc, wrap
from ..layout import (
    CF_BEST_D,
    CF_BEST_T,
    CF_FOLLOW_D,
    CI_COMPLETED,
    EVT_FOLLOW,
    EVT_LEAVE_FOLLOW,
    MODE_APPROACH,
    MODE_FOLLOW,
    OF_DT,
    OF_PSI_MO,
    OF_R,
    P_DACT,
    P_FOLLOWC,
    P_KPHEAD,
    P_STUCKW,
    P_V0,
    SIDE_LEFT,
    SIDE_RIGHT,
)
from .events import event
from .monitor import no_progress, revisiting
from .perceive import SF_GMIN_DT, SF_LOWER, SF_UPPER, SI_ACTIVE

__all__ = ["BLEND", "ENGAGE_FRACTION", "RELEASE_PROGRESS", "engage", "release", "nearest", "follow",
           "follow_mode"]

# The escape hands back only this much closer to T than it began [m]: any step > 0
# keeps each hand-back strictly closer than the last.
RELEASE_PROGRESS = 0.1
# The escape engages after this fraction of stuck_window without progress, revisiting,
# before the paper's law alone would be declared stuck (half of it engaged on a
# rotated paper run, whose avoidance crawls for 11 s).
ENGAGE_FRACTION = 0.75
# Spheres within this much of the nearest clearance shape the followed boundary [m].
BLEND = 0.3


@jit
def engage(CF, CI, P, EV, i, t, px, py, d_t, side):
    """True (and the follow event) when the paper's law would be stuck here: for
    ENGAGE_FRACTION of stuck_window no progress towards T, and revisiting."""
    window = ENGAGE_FRACTION * P[i, P_STUCKW]
    if not (no_progress(CF, P, i, t, d_t, window) and revisiting(CF, CI, P, i, px, py, window)):
        return False
    CF[i, CF_FOLLOW_D] = min(CF[i, CF_BEST_D], d_t)
    CF[i, CF_BEST_T] = t  # the escape gets a whole stuck window of its own
    event(EV, CI, i, t, EVT_FOLLOW, -1, d_t, side)
    return True


@jit
def release(CF, CI, P, EV, i, t, d_t, rel_t, n_groups, scratch_f):
    """True (and the leave_follow event) when the escape hands back to the law: T
    closer than when it began by stuck_progress, and the bearing to T, rel_t [rad]
    from the heading, outside every armed group within D_active."""
    if d_t >= CF[i, CF_FOLLOW_D] - RELEASE_PROGRESS:
        return False
    for g in range(n_groups):
        if (scratch_f[SF_GMIN_DT, g] <= P[i, P_DACT]
                and in_arc(rel_t, scratch_f[SF_LOWER, g], scratch_f[SF_UPPER, g])):
            return False
    event(EV, CI, i, t, EVT_LEAVE_FOLLOW, -1, d_t, 0)
    CI[i, CI_COMPLETED] = 1
    return True


@jit
def nearest(OF, i, m, scratch_i):
    """The detected sphere of least clearance Dt - R and that clearance [m]; (-1, inf)
    with none detected."""
    near = -1
    best = math.inf
    for j in range(m):
        if scratch_i[SI_ACTIVE, j] != 0 and OF[i, j, OF_DT] - OF[i, j, OF_R] < best:
            best = OF[i, j, OF_DT] - OF[i, j, OF_R]
            near = j
    return near, best


@jit
def follow(P, TGT, OF, i, m, px, py, psi_m, side, scratch_i):
    """Set point of the boundary following: along the nearest detected sphere's
    boundary, obstacle on the right when ``side`` is left (+1) and on the left
    otherwise, steered towards follow_clearance; the law's interface of
    :mod:`.laws` (a velocity set point, the body turning to face it)."""
    v0 = P[i, P_V0]
    near, best = nearest(OF, i, m, scratch_i)
    if near < 0:
        dx = TGT[i, 0] - px
        dy = TGT[i, 1] - py
        d = math.hypot(dx, dy)
        ux = dx / d if d > 1e-9 else 0.0
        uy = dy / d if d > 1e-9 else 0.0
    else:
        # the direction towards the obstacles: the spheres' directions weighted by how
        # near each is to the nearest, so the boundary of overlapping or close spheres
        # is followed as one smooth curve instead of chattering where two meet
        nx = 0.0
        ny = 0.0
        for j in range(m):
            if scratch_i[SI_ACTIVE, j] != 0:
                w = math.exp(-(OF[i, j, OF_DT] - OF[i, j, OF_R] - best) / BLEND)
                nx += w * math.cos(OF[i, j, OF_PSI_MO])
                ny += w * math.sin(OF[i, j, OF_PSI_MO])
        n = math.hypot(nx, ny)
        if n < 1e-9:  # between two spheres exactly: the nearest one's direction
            nx = math.cos(OF[i, near, OF_PSI_MO])
            ny = math.sin(OF[i, near, OF_PSI_MO])
        else:
            nx /= n
            ny /= n
        if side == SIDE_LEFT:
            ux, uy = -ny, nx
        else:
            ux, uy = ny, -nx
        c_ref = P[i, P_FOLLOWC]
        pull = min(1.0, max(-1.0, (best - c_ref) / c_ref))
        ux += pull * nx
        uy += pull * ny
        u = math.hypot(ux, uy)
        ux /= u
        uy /= u
    omega = P[i, P_KPHEAD] * wrap(math.atan2(uy, ux) - psi_m)
    return v0, omega, False, v0 * ux, v0 * uy


@jit
def follow_mode(CF, CI, P, TGT, OF, EV, i, t, m, mode, px, py, psi_m, d_t, n_groups, side,
                escape_on, scratch_f, scratch_i):
    """The escape's part of the mode machine: returns (mode, side, engaged).

    The bearing to T and the nearest sphere are worked out only when the escape
    is engaged or hands back, not at every update."""
    if mode == MODE_FOLLOW:
        rel_t = wrap(math.atan2(TGT[i, 1] - py, TGT[i, 0] - px) - psi_m)
        if release(CF, CI, P, EV, i, t, d_t, rel_t, n_groups, scratch_f):
            return MODE_APPROACH, side, False
        return MODE_FOLLOW, side, True
    if escape_on and engage(CF, CI, P, EV, i, t, px, py, d_t, 0):
        # round the nearest sphere on the side T lies on, seen from here
        near, _ = nearest(OF, i, m, scratch_i)
        psi_t = math.atan2(TGT[i, 1] - py, TGT[i, 0] - px)
        fside = SIDE_LEFT
        if near >= 0 and wrap(psi_t - OF[i, near, OF_PSI_MO]) < 0.0:
            fside = SIDE_RIGHT
        return MODE_FOLLOW, fside, True
    return mode, side, False
