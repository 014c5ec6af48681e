"""Meshes of the viewer, built once with trimesh.

The vehicle is drawn in its body frame (x forward, y left, z up, origin at the
centre of mass) in the "+" layout of eq. 2: rotor 1 at +x (front), 2 at -y,
3 at -x, 4 at +y. Its size follows :class:`~quadavoid_app.core.VehicleParams`:
the rotors sit ``arm_length`` from the centre and the rotor discs reach out to
``radius`` (R_mc, propellers included), so the drawn vehicle is exactly the
disc the boundary spheres were inflated by.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import trimesh

from ..shapes import obstacle_body

__all__ = ["vehicle_mesh", "unit_wedge", "unit_circle_segments", "obstacle_body", "section_segments"]

_BODY = (60, 64, 72)
_ARM = (110, 116, 126)
_MOTOR = (35, 35, 40)
_ROTOR = (170, 205, 235)
_ROTOR_FRONT = (255, 120, 40)
_NOSE = (230, 40, 40)


def _painted(mesh: trimesh.Trimesh, rgb: tuple[int, int, int]) -> trimesh.Trimesh:
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=np.array([*rgb, 255], dtype=np.uint8))
    return mesh


def vehicle_mesh(arm_length: float = 0.23, radius: float = 0.35) -> trimesh.Trimesh:
    """The quadcopter in its body frame.

    Args:
        arm_length: Centre-to-rotor distance l in [m].
        radius: R_mc, vehicle radius including propellers, in [m].

    Returns:
        One mesh with vertex colours: body, two arms, four motors, four rotor
        discs (the front one orange) and a red nose cone pointing along +x.
    """
    rotor_radius = max(0.02, radius - arm_length)
    parts: list[trimesh.Trimesh] = []
    body_size = max(0.06, 0.55 * arm_length)
    parts.append(_painted(trimesh.creation.box((body_size, body_size, 0.05)), _BODY))
    arm_w = 0.11 * arm_length
    parts.append(_painted(trimesh.creation.box((2 * arm_length, arm_w, 0.02)), _ARM))
    parts.append(_painted(trimesh.creation.box((arm_w, 2 * arm_length, 0.02)), _ARM))
    rotor_xy = [(arm_length, 0.0), (0.0, -arm_length), (-arm_length, 0.0), (0.0, arm_length)]
    for k, (x, y) in enumerate(rotor_xy):
        motor = trimesh.creation.cylinder(radius=0.1 * arm_length, height=0.05, sections=16)
        motor.apply_translation((x, y, 0.025))
        parts.append(_painted(motor, _MOTOR))
        disc = trimesh.creation.cylinder(radius=rotor_radius, height=0.008, sections=32)
        disc.apply_translation((x, y, 0.054))
        parts.append(_painted(disc, _ROTOR_FRONT if k == 0 else _ROTOR))
    nose = trimesh.creation.cone(radius=0.35 * body_size, height=0.9 * body_size, sections=16)
    # The cone is built along +z: turn it to point along +x, then put it in front of the body.
    nose.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0.0, 1.0, 0.0)))
    nose.apply_translation((0.5 * body_size, 0.0, 0.0))
    parts.append(_painted(nose, _NOSE))
    mesh = trimesh.util.concatenate(parts)
    assert isinstance(mesh, trimesh.Trimesh)
    return mesh


def unit_wedge() -> tuple[np.ndarray, np.ndarray]:
    """A flat triangle with its apex at the origin and far corners at (1, +1, 0), (1, -1, 0).

    Scaled by (L cos beta, L sin beta, 1) and turned by psi_mo it spans the
    collision cone from the vehicle to the two tangent points (eqs. 6-8).

    Returns:
        (vertices (3, 3), faces (1, 3)).
    """
    vertices = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.0]], dtype=np.float32)
    faces = np.array([[0, 2, 1]], dtype=np.uint32)
    return vertices, faces


@lru_cache(maxsize=8)
def unit_circle_segments(n: int = 96) -> np.ndarray:
    """A unit circle in the xy plane as (n, 2, 3) line segments (one read-only array per ``n``:
    the viewer draws with it at every frame)."""
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    pts = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    segments = np.stack([pts[:-1], pts[1:]], axis=1)
    segments.setflags(write=False)
    return segments


def section_segments(circles: list[tuple[float, float, float]], z: float, n: int = 48) -> np.ndarray:
    """Circles (x, y, r) [m] in the plane at height z [m] as (k n, 2, 3) line segments."""
    if not circles:
        return np.zeros((0, 2, 3))
    c = np.asarray(circles, dtype=float).reshape(-1, 3)
    scale = np.zeros((len(c), 1, 1, 3))
    scale[:, 0, 0, :2] = c[:, 2:3]
    offset = np.full((len(c), 1, 1, 3), z)
    offset[:, 0, 0, :2] = c[:, :2]
    return (unit_circle_segments(n) * scale + offset).reshape(-1, 2, 3)
