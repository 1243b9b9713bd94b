"""Upright minimum-volume box (rotation about world z only) used for the slot poses.

`real2sim.perception.boxes.fit_min_volume_box` is the project's general box fitter; the model
needs a small, dependency-free version that runs per slot inside the forward pass, so this
module keeps its own: convex hull in xy (monotone chain) + rotating edges -> min-area rectangle,
z from the lowest to the highest point.
"""
from __future__ import annotations

import numpy as np


def compute_hull_2d(points_xy: np.ndarray) -> np.ndarray:
    """(H, 2) convex hull vertices (counter-clockwise) of (N, 2) points; N >= 1."""
    pts = np.unique(np.round(points_xy, 9), axis=0)
    if len(pts) <= 2:
        return pts
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and np.cross(out[-1] - out[-2], p - out[-2]) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def fit_upright_box(points_world: np.ndarray, min_extent_m: float = 1e-3
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-volume box with a vertical axis around (N, 3) world points.

    Returns center (3,), rotation (3, 3) world_from_box (columns: box x, y, z=world z),
    extents (3,) full edge lengths in metres (at least min_extent_m). The box x axis is the
    longer horizontal side, with yaw in [0, pi) so the result does not depend on point order.
    """
    pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return np.zeros(3), np.eye(3), np.full(3, min_extent_m)
    hull = compute_hull_2d(pts[:, :2])
    best = (np.inf, 0.0)
    if len(hull) >= 3:
        edges = np.roll(hull, -1, axis=0) - hull
        for angle in np.unique(np.round(np.mod(np.arctan2(edges[:, 1], edges[:, 0]),
                                                 np.pi / 2), 12)):
            c, s = np.cos(angle), np.sin(angle)
            proj = hull @ np.array([[c, -s], [s, c]])
            area = np.prod(proj.max(0) - proj.min(0))
            if area < best[0] - 1e-15:
                best = (area, angle)
    elif len(hull) == 2:
        d = hull[1] - hull[0]
        best = (0.0, float(np.arctan2(d[1], d[0])))
    yaw = best[1]
    c, s = np.cos(yaw), np.sin(yaw)
    axes = np.array([[c, -s], [s, c]])  # columns: box x, box y in world xy
    proj = pts[:, :2] @ axes
    lo, hi = proj.min(0), proj.max(0)
    ext_xy = hi - lo
    if ext_xy[1] > ext_xy[0]:  # x along the longer side
        axes = np.stack([axes[:, 1], -axes[:, 0]], axis=1)
        ext_xy = ext_xy[::-1]
        proj = pts[:, :2] @ axes
        lo, hi = proj.min(0), proj.max(0)
    if np.arctan2(axes[1, 0], axes[0, 0]) < 0 or np.arctan2(axes[1, 0], axes[0, 0]) >= np.pi:
        axes = -axes  # yaw in [0, pi): flip both axes (still right-handed with z)
        proj = pts[:, :2] @ axes
        lo, hi = proj.min(0), proj.max(0)
    centre_xy = axes @ ((lo + hi) / 2)
    z_lo, z_hi = pts[:, 2].min(), pts[:, 2].max()
    rotation = np.eye(3)
    rotation[:2, :2] = axes
    center = np.array([centre_xy[0], centre_xy[1], (z_lo + z_hi) / 2])
    extents = np.maximum(np.array([ext_xy[0], ext_xy[1], z_hi - z_lo]), min_extent_m)
    return center, rotation, extents
