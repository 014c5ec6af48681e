"""Rotations, pure numpy. Quaternions are (w, x, y, z); Euler angles are the
paper's roll phi, pitch theta, yaw psi applied as R = Rz(psi) Ry(theta) Rx(phi)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["euler_to_quat_wxyz", "yaw_to_quat_wxyz"]


def euler_to_quat_wxyz(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll), angles in [rad]."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def yaw_to_quat_wxyz(yaw: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation by ``yaw`` [rad] about +z."""
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])
