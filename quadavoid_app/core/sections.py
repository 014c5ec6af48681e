"""An obstacle's section by the horizontal plane at the vehicle's altitude.

The paper's law is planar: it flies at one altitude and sees circles. Each
obstacle row (sphere or vertical cylinder, see :mod:`.layout`) is cut by the
plane z = pz, and the law sees the circle that results, or nothing. Range and
clearance are measured in 3D, so a sphere far above the plane is no threat
and an obstacle passed over is passed at its true distance.

While the vehicle changes altitude the law sees, instead, the widest section
over the altitude band it is about to sweep (:func:`band_section`), cut back
where the vertical line through the vehicle meets the obstacle
(:func:`vertical_limits`): the vertical barrier keeps the vehicle out of that
part of the band, so a section never grows onto the vehicle.
"""

from __future__ import annotations

import math

import numpy as np

from ._compile import jit
from .layout import N_OB, OB_BASE, OB_R, OB_SHAPE, OB_TOP, OB_X, OB_Y, OB_Z, SHAPE_CYLINDER

__all__ = ["section", "band_section", "vertical_limits", "pack_rows", "clearance",
           "ALTITUDE_DEADBAND", "VERTICAL_MARGIN"]

ALTITUDE_DEADBAND = 0.01
"""A sphere's centre within this height of the plane [m] is taken as in it: the
altitude loop's jitter (3.4 mm at most over the paper's four runs) then leaves
the paper's planar geometry bit for bit. Conservative: the section radius is
larger than the exact one by at most ALTITUDE_DEADBAND^2 / (2 R) (0.1 mm at
R = 0.45 m) and the clearance smaller by at most ALTITUDE_DEADBAND^2 / (2 Dt)."""


@jit
def section(OBS, i, j, dt, pz, r_mc):
    """Obstacle j of vehicle i cut at altitude pz [m], seen from planar distance dt [m].

    Args:
        dt: Distance in the plane from the vehicle to the obstacle's centre or axis [m].
        pz: Vehicle altitude [m].
        r_mc: Vehicle radius R_mc [m].

    Returns:
        (Rs, d3, RB): the section's radius [m] (0 when the plane misses the
        boundary), the 3D range [m] and the 3D boundary radius R_ob + R_mc [m],
        with d3 - RB the clearance between the vehicle's and the obstacle's surfaces.

        Sphere: Rs = sqrt(RB^2 - dz^2) while |dz| < RB, d3 = |(dt, dz)|.
        Cylinder: Rs = RB while pz is within [base - R_mc, top + R_mc]; d3 is
        R_ob plus the distance to the solid cylinder (dt inside its height band).
    """
    r_ob = OBS[i, j, OB_R]
    RB = r_mc + r_ob
    if OBS[i, j, OB_SHAPE] == SHAPE_CYLINDER:
        v = max(OBS[i, j, OB_BASE] - pz, pz - OBS[i, j, OB_TOP])  # > 0 above or below it
        if v <= 0.0:
            return RB, dt, RB
        d3 = r_ob + math.hypot(max(0.0, dt - r_ob), v)
        return (RB if v < r_mc else 0.0), d3, RB
    dz = pz - OBS[i, j, OB_Z]
    if abs(dz) < ALTITUDE_DEADBAND:
        return RB, dt, RB  # in the plane: the paper's case, bit for bit
    if abs(dz) >= RB:
        return 0.0, math.hypot(dt, dz), RB
    return math.sqrt(RB * RB - dz * dz), math.hypot(dt, dz), RB


VERTICAL_MARGIN = 0.05
"""The vertical barrier stops the vehicle this far outside an obstacle's boundary
[m], measured along the radius: more than the altitude loop's overshoot when it
settles from the largest climb rate (the boundary's own altitude is then at least
this much further, since the vertical line meets it more steeply)."""


@jit
def vertical_limits(OBS, i, j, d, pz, r_mc):
    """(floor, ceiling) [m] that obstacle j sets the vehicle's altitude, the vehicle at
    altitude pz [m] and planar distance d [m] from its centre or axis.

    The vertical line at planar distance d meets the obstacle's boundary grown by
    VERTICAL_MARGIN (sphere: within its centre's altitude +/- sqrt((R_B + m)^2 - d^2);
    cylinder: from base - R_mc - m to top + R_mc + m, where :func:`section` sees it):
    below that span it is a ceiling, above it a floor. (-inf, inf) where the line
    misses it, or beside a cylinder (pz within [base - R_mc, top + R_mc], where its
    circle is seen whole at the vehicle's altitude).
    """
    rb = r_mc + OBS[i, j, OB_R] + VERTICAL_MARGIN
    if d >= rb:
        return -math.inf, math.inf
    if OBS[i, j, OB_SHAPE] == SHAPE_CYLINDER:
        if OBS[i, j, OB_BASE] - r_mc <= pz <= OBS[i, j, OB_TOP] + r_mc:
            # beside its side, which is vertical: climbing or sinking brings it no nearer
            return -math.inf, math.inf
        lo = OBS[i, j, OB_BASE] - r_mc - VERTICAL_MARGIN
        hi = OBS[i, j, OB_TOP] + r_mc + VERTICAL_MARGIN
    else:
        h = math.sqrt(rb * rb - d * d)
        lo = OBS[i, j, OB_Z] - h
        hi = OBS[i, j, OB_Z] + h
    if pz < 0.5 * (lo + hi):
        return -math.inf, lo
    return hi, math.inf


@jit
def band_section(OBS, i, j, dt, pz, z_lo, z_hi, drift, r_mc):
    """Obstacle j over the altitude band [z_lo, z_hi] [m] (holding pz) that the vehicle
    is about to sweep; returns (Rs, d3, RB) as :func:`section`, with Rs the widest
    section in the band and d3 the range at pz.

    The band is cut at obstacle j's :func:`vertical_limits` taken drift [m] nearer
    (the way the vehicle may fly before they are measured again), which the vertical
    barrier keeps the vehicle within: the section at the cut is narrower than that
    distance, so settling onto an altitude never grows the section onto the vehicle.
    A vehicle already past the cut (within VERTICAL_MARGIN of the boundary) sees
    the section at pz. A band of no height (z_lo = z_hi) is :func:`section` at pz.
    """
    rs, d3, rb = section(OBS, i, j, dt, pz, r_mc)
    if z_lo == z_hi:
        return rs, d3, rb
    floor, ceiling = vertical_limits(OBS, i, j, max(0.0, dt - drift), pz, r_mc)
    lo = max(z_lo, floor)
    hi = min(z_hi, ceiling)
    if pz < lo or pz > hi:
        return rs, d3, rb
    # the widest section in the band: where the band comes nearest the centre's altitude
    # (a sphere's section, and a cylinder's, only widens towards it)
    zn = min(hi, max(lo, OBS[i, j, OB_Z]))
    if zn != pz:
        rs = max(rs, section(OBS, i, j, dt, zn, r_mc)[0])
    return rs, d3, rb


def pack_rows(rows, out):
    """Write obstacle rows ``(shape, x, y, z, R_ob, base, top)`` into ``out`` (n, N_OB)."""
    if len(rows) == 0:
        return
    a = np.asarray(rows, dtype=float).reshape(len(rows), 7)
    for k, col in enumerate((OB_SHAPE, OB_X, OB_Y, OB_Z, OB_R, OB_BASE, OB_TOP)):
        out[:len(a), col] = a[:, k]


def clearance(rows, point, r_mc):
    """Least 3D clearance [m] between a vehicle of radius r_mc [m] at ``point`` and
    the obstacle rows (negative inside); infinite for no rows."""
    obs = np.zeros((1, max(1, len(rows)), N_OB))
    pack_rows(rows, obs[0])
    best = math.inf
    for j in range(len(rows)):
        dt = math.hypot(obs[0, j, OB_X] - point[0], obs[0, j, OB_Y] - point[1])
        _, d3, RB = section(obs, 0, j, dt, float(point[2]), r_mc)
        best = min(best, d3 - RB)
    return best
