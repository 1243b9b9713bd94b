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


# A box or ellipsoid is the same shape after a half turn about any of its axes (wxyz).
_HALF_TURNS = (np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0, 0.0]),
               np.array([0.0, 0.0, 1.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))


def shape_angle_deg(kind: str, quat_a: np.ndarray, quat_b: np.ndarray) -> float:
    """Angle (degrees) between two orientations of a MuJoCo primitive of type `kind`, up to
    the primitive's own symmetry: none for a sphere, the turn about its axis and end over end
    for a cylinder or capsule (the angle between the axes, either way round), a half turn
    about any axis for a box or ellipsoid; quat_angle_deg for anything else (meshes, planes)."""
    if kind == "sphere":
        return 0.0
    if kind in ("cylinder", "capsule"):
        axes = []
        for quat in (quat_a, quat_b):
            matrix = np.zeros(9)
            mujoco.mju_quat2Mat(matrix, np.asarray(quat, dtype=float) / np.linalg.norm(quat))
            axes.append(matrix.reshape(3, 3)[:, 2])
        return math.degrees(math.acos(min(1.0, abs(float(np.dot(*axes))))))
    if kind in ("box", "ellipsoid"):
        turned = np.zeros(4)
        angles = []
        for half_turn in _HALF_TURNS:
            mujoco.mju_mulQuat(turned, np.asarray(quat_b, dtype=float), half_turn)
            angles.append(quat_angle_deg(quat_a, turned))
        return min(angles)
    return quat_angle_deg(quat_a, quat_b)

