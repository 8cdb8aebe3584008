"""Small frame helpers shared by the platform modules (quaternions are [w, x, y, z] unless
a name says ``xyzw``)."""

from __future__ import annotations

import numpy as np


def yaw_to_quat_xyzw(yaw: float) -> np.ndarray:
    """Quaternion [x, y, z, w] of a rotation by ``yaw`` rad about z."""
    return np.array([0.0, 0.0, np.sin(yaw / 2.0), np.cos(yaw / 2.0)])


def quat_xyzw_to_yaw(q: np.ndarray) -> float:
    """Yaw (rad, in (-pi, pi]) of a quaternion [x, y, z, w]."""
    x, y, z, w = q
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def quat_wxyz_to_rotmat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix [3, 3] (body -> world) of a unit quaternion [w, x, y, z]."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def wrap_angle(a):
    """Wrap angles (rad) to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi
