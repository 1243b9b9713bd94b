"""Rigid-transform math shared by every stage (pure numpy; frame names: docs/architecture.md)."""
from __future__ import annotations

import numpy as np


def transform_points(a_from_b: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Points in frame b -> the same points in frame a.

    a_from_b: (4, 4) rigid transform. points_b: (N, 3) or (3,) float, metres.
    Returns an array of the shape of points_b.
    """
    return points_b @ a_from_b[:3, :3].T + a_from_b[:3, 3]
