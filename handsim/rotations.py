"""Rotation helpers (thin wrappers over scipy.spatial.transform.Rotation)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def matrix_to_quat_xyzw(rotation: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> (4,) quaternion in PyBullet's (x, y, z, w) order."""
    return Rotation.from_matrix(rotation).as_quat()


def quat_xyzw_to_matrix(quat) -> np.ndarray:
    """(4,) PyBullet quaternion -> (3, 3) rotation."""
    return Rotation.from_quat(np.asarray(quat, dtype=float)).as_matrix()


def pose_matrix(rotation: np.ndarray, position) -> np.ndarray:
    """(4, 4) homogeneous transform from a rotation (3, 3) and a position (3,)."""
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = position
    return t


def random_rotations(n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3, 3) rotations uniform on SO(3) (not uniform Euler angles)."""
    return Rotation.random(n, random_state=rng).as_matrix()
