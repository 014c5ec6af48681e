"""A mesh obstacle's own surface: exact distance and inside test against its triangles.

The guidance steers round a mesh's covering columns (circles that contain it);
collision and clearance are measured against the triangles themselves. Each
covering column's kernel row names the triangles that reach into its height
band (OB_TRI0, OB_NTRI of :mod:`.layout`), rows of the fleet's triangle table
``TRI`` (one triangle a row, its three corners (x, y, z) in [m], world frame at
t = 0; a moving mesh's rows carry its displacement, the point is moved back
instead of the triangles).

Why the band's triangles suffice: the surface point nearest the vehicle lies in
some column (the columns contain the mesh) and in a triangle that reaches that
column's band, so the least distance over the columns near the vehicle is the
exact one. A horizontal ray from a point at a height inside the band crosses only
triangles that reach the band, so the band's triangles alone tell inside from
outside there (the parity of the crossings).
"""

from __future__ import annotations

import math

from ._compile import jit
from .layout import OB_BASE, OB_NTRI, OB_TOP, OB_TRI0, OB_X, OB_X0, OB_Y, OB_Y0, OB_Z, OB_Z0

__all__ = ["EXACT_REACH", "N_TRI", "point_triangle_sq", "ray_crosses", "surface_distance"]

N_TRI = 9
"""Columns of the triangle table: corners a, b, c, (x, y, z) each [m]."""
EXACT_REACH = 1.0
"""A column's triangles are measured while the covering's clearance is below this [m];
farther out, the covering's clearance (a lower bound on the true one) is reported."""
# the inside test's ray runs horizontally along this direction: not along an axis, so
# that it does not graze the edges of axis-aligned meshes (boxes, prisms)
_RAY_X = 0.8775825618903728
_RAY_Y = 0.479425538604203


@jit
def point_triangle_sq(px, py, pz, TRI, k):
    """Squared distance [m^2] from (px, py, pz) to triangle k of ``TRI`` (its nearest
    point by the triangle's regions: corners, edges, face; Ericson 2005, 5.1.5)."""
    ax, ay, az = TRI[k, 0], TRI[k, 1], TRI[k, 2]
    bx, by, bz = TRI[k, 3], TRI[k, 4], TRI[k, 5]
    cx, cy, cz = TRI[k, 6], TRI[k, 7], TRI[k, 8]
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        qx, qy, qz = ax, ay, az
    else:
        bpx, bpy, bpz = px - bx, py - by, pz - bz
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        cpx, cpy, cpz = px - cx, py - cy, pz - cz
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0.0 and d4 <= d3:
            qx, qy, qz = bx, by, bz
        elif d6 >= 0.0 and d5 <= d6:
            qx, qy, qz = cx, cy, cz
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            s = d1 / (d1 - d3)
            qx, qy, qz = ax + s * abx, ay + s * aby, az + s * abz
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            s = d2 / (d2 - d6)
            qx, qy, qz = ax + s * acx, ay + s * acy, az + s * acz
        elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            s = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            qx, qy, qz = bx + s * (cx - bx), by + s * (cy - by), bz + s * (cz - bz)
        else:
            den = 1.0 / (va + vb + vc)
            v = vb * den
            w = vc * den
            qx = ax + abx * v + acx * w
            qy = ay + aby * v + acy * w
            qz = az + abz * v + acz * w
    dx, dy, dz = px - qx, py - qy, pz - qz
    return dx * dx + dy * dy + dz * dz


@jit
def ray_crosses(px, py, pz, TRI, k):
    """True if the horizontal ray from (px, py, pz) along (_RAY_X, _RAY_Y, 0) crosses
    triangle k of ``TRI`` (Moeller and Trumbore 1997)."""
    ax, ay, az = TRI[k, 0], TRI[k, 1], TRI[k, 2]
    e1x, e1y, e1z = TRI[k, 3] - ax, TRI[k, 4] - ay, TRI[k, 5] - az
    e2x, e2y, e2z = TRI[k, 6] - ax, TRI[k, 7] - ay, TRI[k, 8] - az
    # h = dir x e2, with dir = (_RAY_X, _RAY_Y, 0)
    hx = _RAY_Y * e2z
    hy = -_RAY_X * e2z
    hz = _RAY_X * e2y - _RAY_Y * e2x
    det = e1x * hx + e1y * hy + e1z * hz
    if abs(det) < 1e-14:
        return False  # the ray runs in the triangle's plane
    inv = 1.0 / det
    sx, sy, sz = px - ax, py - ay, pz - az
    u = (sx * hx + sy * hy + sz * hz) * inv
    if u < 0.0 or u > 1.0:
        return False
    qx = sy * e1z - sz * e1y
    qy = sz * e1x - sx * e1z
    qz = sx * e1y - sy * e1x
    v = (_RAY_X * qx + _RAY_Y * qy) * inv
    if v < 0.0 or u + v > 1.0:
        return False
    return (e2x * qx + e2y * qy + e2z * qz) * inv > 0.0


@jit
def surface_distance(OBS, TRI, i, j, px, py, pz):
    """Signed distance [m] from (px, py, pz) to the surface of the mesh whose covering
    column is vehicle i's row j, over the triangles of the row's band: negative inside
    (told only while pz lies in the band; elsewhere another column's band tells it)."""
    # the triangles are where the mesh was at t = 0: the point is moved back instead
    qx = px - (OBS[i, j, OB_X] - OBS[i, j, OB_X0])
    qy = py - (OBS[i, j, OB_Y] - OBS[i, j, OB_Y0])
    qz = pz - (OBS[i, j, OB_Z] - OBS[i, j, OB_Z0])
    k0 = int(OBS[i, j, OB_TRI0])
    best = math.inf
    crossings = 0
    in_band = OBS[i, j, OB_BASE] <= pz <= OBS[i, j, OB_TOP]
    for k in range(k0, k0 + int(OBS[i, j, OB_NTRI])):
        d2 = point_triangle_sq(qx, qy, qz, TRI, k)
        if d2 < best:
            best = d2
        if in_band and ray_crosses(qx, qy, qz, TRI, k):
            crossings += 1
    d = math.sqrt(best)
    return -d if crossings % 2 == 1 else d
