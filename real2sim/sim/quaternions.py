"""Unit quaternions (w, x, y, z), MuJoCo's convention, for the scene writer, the settle check,
scene.json and `real2sim diff`."""
from __future__ import annotations

import math

import mujoco
import numpy as np


def quat_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion wxyz of a (3, 3) rotation, sign fixed so w >= 0 (stable files)."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    return -quat if quat[0] < 0 else quat


def quat_angle_deg(quat_a: np.ndarray, quat_b: np.ndarray) -> float:
    """Angle of the rotation between two (4,) quaternions wxyz (normalised here), degrees in
    [0, 180]; q and -q are the same rotation."""
    quat_a, quat_b = np.asarray(quat_a, dtype=float), np.asarray(quat_b, dtype=float)
    dot = abs(float(np.dot(quat_a / np.linalg.norm(quat_a), quat_b / np.linalg.norm(quat_b))))
    return math.degrees(2.0 * math.acos(min(1.0, dot)))
