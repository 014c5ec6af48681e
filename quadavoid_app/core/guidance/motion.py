"""Obstacle motion: where each obstacle is at simulated time t, and how fast it moves.

An obstacle is at rest, moves at a constant velocity, or follows a polyline
at constant speed (looping or stopping at its end). Its position is a pure
function of t (no integration, so no drift and no dependence on the step),
moved at every guidance update, before perception: the guidance sees the
obstacles where they are at its own time. At rest nothing is written, so a
static scenario computes exactly what it did before obstacles could move.
"""

from __future__ import annotations

import math

from .._compile import jit
from ..layout import (
    MOTION_PATH,
    MOTION_STATIC,
    MOTION_VELOCITY,
    OB_BASE,
    OB_LOOP,
    OB_MOTION,
    OB_NWP,
    OB_SPEED,
    OB_TOP,
    OB_VX,
    OB_VY,
    OB_VZ,
    OB_WP,
    OB_X,
    OB_X0,
    OB_Y,
    OB_Y0,
    OB_Z,
    OB_Z0,
)

__all__ = ["displacement", "move_obstacles", "obstacle_track"]


@jit
def _path_point(row, s):
    """Offset from the first waypoint and velocity direction at arc length s [m] of
    a path (the OBS row of one obstacle); returns (dx, dy, dz, ux, uy, uz), u a unit
    vector, or zero once a path without loop has ended."""
    n = int(row[OB_NWP])
    loop = row[OB_LOOP] != 0.0
    n_seg = n if loop else n - 1
    total = 0.0
    for k in range(n_seg):
        a = OB_WP + 3 * k
        b = OB_WP + 3 * ((k + 1) % n)
        total += math.sqrt((row[b] - row[a]) ** 2 + (row[b + 1] - row[a + 1]) ** 2
                           + (row[b + 2] - row[a + 2]) ** 2)
    if total <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if loop:
        s = s % total
    elif s >= total:
        last = OB_WP + 3 * (n - 1)
        return row[last], row[last + 1], row[last + 2], 0.0, 0.0, 0.0
    for k in range(n_seg):
        a = OB_WP + 3 * k
        b = OB_WP + 3 * ((k + 1) % n)
        ex = row[b] - row[a]
        ey = row[b + 1] - row[a + 1]
        ez = row[b + 2] - row[a + 2]
        seg = math.sqrt(ex * ex + ey * ey + ez * ez)
        if seg > 0.0 and (s < seg or k == n_seg - 1):
            f = min(s, seg) / seg
            return (row[a] + f * ex, row[a + 1] + f * ey, row[a + 2] + f * ez,
                    ex / seg, ey / seg, ez / seg)
        s -= seg
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0  # not reached: the last segment takes the rest


@jit
def displacement(OBS, i, j, t):
    """Displacement of obstacle j of vehicle i at time t [s] from its position at
    t = 0, and its velocity: (dx, dy, dz [m], vx, vy, vz [m/s])."""
    row = OBS[i, j]
    kind = int(row[OB_MOTION])
    if kind == MOTION_VELOCITY:
        return row[OB_VX] * t, row[OB_VY] * t, row[OB_VZ] * t, row[OB_VX], row[OB_VY], row[OB_VZ]
    if kind == MOTION_PATH:
        speed = row[OB_SPEED]
        dx, dy, dz, ux, uy, uz = _path_point(row, speed * t)
        return dx, dy, dz, speed * ux, speed * uy, speed * uz
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@jit
def move_obstacles(OBS, NOBS, i, t):
    """Put vehicle i's moving obstacles where they are at time t [s]; a cylinder's
    bottom and top faces move with its axis (a moving mesh is a stack of cylinder
    rows sharing one motion, so every row of it moves alike)."""
    for j in range(NOBS[i]):
        if int(OBS[i, j, OB_MOTION]) != MOTION_STATIC:
            dx, dy, dz, vx, vy, vz = displacement(OBS, i, j, t)
            OBS[i, j, OB_X] = OBS[i, j, OB_X0] + dx
            OBS[i, j, OB_Y] = OBS[i, j, OB_Y0] + dy
            z = OBS[i, j, OB_Z0] + dz
            lift = z - OBS[i, j, OB_Z]
            OBS[i, j, OB_Z] = z
            OBS[i, j, OB_BASE] += lift
            OBS[i, j, OB_TOP] += lift
            if int(OBS[i, j, OB_MOTION]) == MOTION_PATH:
                OBS[i, j, OB_VX] = vx
                OBS[i, j, OB_VY] = vy
                OBS[i, j, OB_VZ] = vz


@jit
def obstacle_track(OBS, i, m, times, out):
    """Positions of vehicle i's first m obstacles at each of ``times`` [s] into
    ``out`` (len(times), m, 3) [m]: the obstacles' paths over a run, for results."""
    for k in range(times.shape[0]):
        for j in range(m):
            dx, dy, dz, _, _, _ = displacement(OBS, i, j, times[k])
            out[k, j, 0] = OBS[i, j, OB_X0] + dx
            out[k, j, 1] = OBS[i, j, OB_Y0] + dy
            out[k, j, 2] = OBS[i, j, OB_Z0] + dz
