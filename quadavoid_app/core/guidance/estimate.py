"""What the guidance knows: the truth, or an estimate of it (``perception``).

With perception set, the guidance works on an estimate of the obstacles, written at
each update into the fleet's estimate rows ``OBE`` (the layout of ``OBS``), and of
the vehicle's own position and velocity; the monitors (collision, clearance) go on
measuring the truth in ``OBS``. The estimate is a pure function of the truth, the
time and the seed, so it needs no memory and is the same whichever fleet flies it:

- frames: the obstacles are seen in frames, one every 1/rate [s] (with rate 0, one
  at every guidance update); at time t the guidance has the newest frame taken at
  or before t - latency, and it shows the obstacles where they were when it was
  taken (their motion is a function of time); before the first frame, none;
- in each frame, each obstacle is missing with probability ``miss_probability``,
  and its centre, radius and velocity are off by their bias plus a normal draw
  (per axis) of the standard deviation given, drawn afresh each frame;
- the vehicle's own position and velocity are off by a normal draw (per axis) at
  each guidance update, with no latency (an inertial and satellite estimate is
  fresh where obstacle detection is not).

The draws are :func:`..noise.normal` of (seed, quantity, frame, obstacle row), so a
frame held over several updates holds its draws. A mesh's covering columns are
rows of their own here, each drawn alike.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._compile import jit
from ..layout import (
    MOTION_STATIC,
    N_OB,
    OB_BASE,
    OB_MOTION,
    OB_R,
    OB_TOP,
    OB_VX,
    OB_VY,
    OB_VZ,
    OB_X,
    OB_Y,
    OB_Z,
    P_BOBR,
    P_BOBVX,
    P_BOBX,
    P_CTRL_EVERY,
    P_DT,
    P_FRAME,
    P_LAT,
    P_MISS,
    P_NOBP,
    P_NOBR,
    P_NOBV,
    P_NPOS,
    P_NVEL,
    P_PERC,
    P_PSEED,
)
from ..noise import normal, uniform
from .motion import move_obstacles

__all__ = ["HIDDEN", "MIN_RADIUS", "pack_perception", "frame", "estimate", "own_estimate"]

HIDDEN = 1.0e9
"""Where a missed obstacle is put in the estimate (x and y) [m]: beyond any sensor."""
MIN_RADIUS = 1.0e-3
"""The least estimated radius [m]: noise never turns an obstacle into nothing."""

# the draws' streams: own position (x, y, z), velocity (x, y), a miss, an obstacle's
# centre (x, y, z), its radius, its velocity (x, y, z)
S_PX, S_VX, S_MISS, S_OBX, S_OBR, S_OBV = 0, 3, 5, 6, 9, 10


def pack_perception(p: np.ndarray, q: Any) -> None:
    """The perception ``q`` (:class:`..params.PerceptionParams`) into a parameter row."""
    p[P_PERC] = 1.0 if q.on else 0.0
    p[P_PSEED] = q.seed
    p[P_NPOS] = q.position_noise
    p[P_NVEL] = q.velocity_noise
    p[P_NOBP] = q.obstacle_noise
    p[P_BOBX:P_BOBX + 3] = q.obstacle_bias
    p[P_NOBR] = q.radius_noise
    p[P_BOBR] = q.radius_bias
    p[P_NOBV] = q.obstacle_velocity_noise
    p[P_BOBVX:P_BOBVX + 3] = q.obstacle_velocity_bias
    p[P_LAT] = q.latency
    p[P_FRAME] = 1.0 / q.rate if q.rate > 0.0 else 0.0
    p[P_MISS] = q.miss_probability


@jit
def update_index(P, i, t):
    """The guidance update at time t [s] of vehicle i, counted from 0."""
    return int(round(t / (P[i, P_DT] * P[i, P_CTRL_EVERY])))


@jit
def frame(P, i, t):
    """(index, time [s]) of the newest obstacle frame vehicle i has at time t [s];
    index -1 before the first."""
    seen = t - P[i, P_LAT]
    period = P[i, P_FRAME]
    if period > 0.0:
        k = int(math.floor(seen / period + 1e-9))
        at = k * period
    else:
        k = update_index(P, i, seen) if seen >= -1e-12 else -1
        at = seen
    if seen < -1e-12:
        return -1, at
    return k, at


@jit
def _hide(OBE, i, j):
    OBE[i, j, OB_X] = HIDDEN
    OBE[i, j, OB_Y] = HIDDEN
    OBE[i, j, OB_VX] = 0.0
    OBE[i, j, OB_VY] = 0.0
    OBE[i, j, OB_VZ] = 0.0
    OBE[i, j, OB_MOTION] = MOTION_STATIC


@jit
def estimate(OBS, OBE, NOBS, P, i, t):
    """Vehicle i's estimate of its obstacles at time t [s] into OBE (see the module)."""
    m = NOBS[i]
    for j in range(m):
        for c in range(N_OB):
            OBE[i, j, c] = OBS[i, j, c]
    k, at = frame(P, i, t)
    if k < 0:
        for j in range(m):
            _hide(OBE, i, j)
        return
    move_obstacles(OBE, NOBS, i, at)
    seed = int(P[i, P_PSEED])
    miss = P[i, P_MISS]
    s_c = P[i, P_NOBP]
    s_r = P[i, P_NOBR]
    s_v = P[i, P_NOBV]
    for j in range(m):
        if miss > 0.0 and uniform(seed, S_MISS, k, j) < miss:
            _hide(OBE, i, j)
            continue
        dx = P[i, P_BOBX] + (s_c * normal(seed, S_OBX, k, j) if s_c > 0.0 else 0.0)
        dy = P[i, P_BOBX + 1] + (s_c * normal(seed, S_OBX + 1, k, j) if s_c > 0.0 else 0.0)
        dz = P[i, P_BOBX + 2] + (s_c * normal(seed, S_OBX + 2, k, j) if s_c > 0.0 else 0.0)
        OBE[i, j, OB_X] += dx
        OBE[i, j, OB_Y] += dy
        OBE[i, j, OB_Z] += dz
        OBE[i, j, OB_BASE] += dz
        OBE[i, j, OB_TOP] += dz
        dr = P[i, P_BOBR] + (s_r * normal(seed, S_OBR, k, j) if s_r > 0.0 else 0.0)
        OBE[i, j, OB_R] = max(MIN_RADIUS, OBE[i, j, OB_R] + dr)
        for a in range(3):
            dv = P[i, P_BOBVX + a] + (s_v * normal(seed, S_OBV + a, k, j) if s_v > 0.0 else 0.0)
            OBE[i, j, OB_VX + a] += dv


@jit
def own_estimate(P, i, t, px, py, pz, vx, vy):
    """Vehicle i's estimate of its own position (px, py, pz) [m] and velocity (vx, vy)
    [m/s] at time t [s]: the truth given plus the noise of this update."""
    k = update_index(P, i, t)
    seed = int(P[i, P_PSEED])
    s_p = P[i, P_NPOS]
    s_v = P[i, P_NVEL]
    if s_p > 0.0:
        px += s_p * normal(seed, S_PX, k, 0)
        py += s_p * normal(seed, S_PX + 1, k, 0)
        pz += s_p * normal(seed, S_PX + 2, k, 0)
    if s_v > 0.0:
        vx += s_v * normal(seed, S_VX, k, 0)
        vy += s_v * normal(seed, S_VX + 1, k, 0)
    return px, py, pz, vx, vy
