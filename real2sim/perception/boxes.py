"""Minimum-volume oriented bounding boxes (ObPose's pose from shape).

Canonical rotation (columns of table_from_box, right-handed):
  upright boxes: z = table z (the table normal), x = the longer horizontal edge, with its
  sign chosen so that x points along +table x (ties: +table y); y = z cross x.
  3D boxes: z = the box axis closest to table z, pointing up; x = the longer of the other two,
  signed as above; y = z cross x.
Extents are full edge lengths along (x, y, z) of the box.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from real2sim.errors import PerceptionError
from real2sim.types import OrientedBox

MIN_EXTENT_M = 1e-4  # degenerate (flat or collinear) point sets get this thickness
NOISE_BELOW_M = 0.01  # points this far under the table are depth noise of a base on it
MAX_HULL_DIRECTIONS = 256  # hull face normals tried by the 3D search (largest faces first)


def hull_vertices_2d(points_xy: np.ndarray) -> np.ndarray:
    """(V, 2) convex hull vertices of (N, 2) points; the points themselves when degenerate."""
    if len(points_xy) < 3:
        return points_xy
    try:
        return points_xy[ConvexHull(points_xy).vertices]
    except QhullError:
        return points_xy


def fit_min_area_rectangle(points_xy: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Minimum-area enclosing rectangle of (N, 2) points by rotating calipers.

    One side of the optimum lies on a hull edge, so only hull-edge angles are tried.
    Returns (angle rad, centre (2,), sizes (2,)) with sizes along (cos a, sin a) and its normal.
    """
    hull = hull_vertices_2d(points_xy)
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.unique(np.round(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2), 12))
    if len(angles) == 0:
        angles = np.zeros(1)
    best = None
    for angle in angles:
        c, s = np.cos(angle), np.sin(angle)
        local = hull @ np.array([[c, -s], [s, c]])  # columns: the rectangle axes
        lo, hi = local.min(axis=0), local.max(axis=0)
        area = float(np.prod(np.maximum(hi - lo, MIN_EXTENT_M)))
        if best is None or area < best[0] - 1e-15:
            centre = np.array([[c, -s], [s, c]]) @ ((lo + hi) / 2)
            best = (area, float(angle), centre, hi - lo)
    return best[1], best[2], np.maximum(best[3], MIN_EXTENT_M)


def canonicalize_axes(axes: np.ndarray, extents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Order and sign (3, 3) column axes by the module's convention; returns (rotation, extents)."""
    z_id = int(np.argmax(np.abs(axes[2, :])))
    rest = [i for i in range(3) if i != z_id]
    x_id = rest[0] if extents[rest[0]] >= extents[rest[1]] else rest[1]
    y_id = rest[1] if x_id == rest[0] else rest[0]
    z_axis = axes[:, z_id] * (1.0 if axes[2, z_id] >= 0 else -1.0)
    x_axis = axes[:, x_id]
    lead = x_axis[0] if abs(x_axis[0]) > 1e-9 else x_axis[1]
    x_axis = x_axis * (1.0 if lead >= 0 else -1.0)
    y_axis = np.cross(z_axis, x_axis)
    rotation = np.stack([x_axis, y_axis, z_axis], axis=1)
    return rotation, np.array([extents[x_id], extents[y_id], extents[z_id]])


def check_points(points_table: np.ndarray) -> np.ndarray:
    points = np.asarray(points_table, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise PerceptionError(f"cannot fit a box to points of shape {points.shape}; expected a "
                              "non-empty (N, 3) array (an object with no observed points).")
    return points


def fit_min_volume_box(points_table: np.ndarray, upright: bool = True) -> OrientedBox:
    """Minimum-volume oriented box around (N, 3) table-frame points (metres, table z = 0).

    upright: one axis along table z, yaw from the minimum-area rectangle of the xy projection,
    bottom on the table (objects rest on it; points up to NOISE_BELOW_M below it are depth
    noise, deeper ones are kept in the box). Else the general 3D search.
    """
    points = check_points(points_table)
    if not upright:
        return fit_min_volume_box_3d(points)
    angle, centre_xy, sizes = fit_min_area_rectangle(points[:, :2])
    z_top = float(points[:, 2].max())
    # The bottom is the table, not the lowest point, when that lies at most NOISE_BELOW_M
    # under it: depth noise puts a base's points a few mm below z = 0, and a box reaching
    # down to them was lifted out of the table by as much. Points further below are kept.
    z_low = float(points[:, 2].min())
    z_bottom = 0.0 if z_low >= -NOISE_BELOW_M and z_top > 0.0 else min(0.0, z_low)
    c, s = np.cos(angle), np.sin(angle)
    axes = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    extents = np.array([sizes[0], sizes[1], max(z_top - z_bottom, MIN_EXTENT_M)])
    rotation, extents = canonicalize_axes(axes, extents)
    center = np.array([centre_xy[0], centre_xy[1], 0.5 * (z_top + z_bottom)])
    return OrientedBox(center=center, rotation=rotation, extents=extents)


def candidate_directions(points: np.ndarray) -> np.ndarray:
    """(D, 3) unit directions to try as a box axis: PCA axes, table axes, hull face normals."""
    centred = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    directions = [vt, np.eye(3)]
    if len(points) >= 4:
        try:
            hull = ConvexHull(points)
            normals = hull.equations[:, :3]
            tri = points[hull.simplices]
            areas = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
            order = np.argsort(-areas, kind="stable")[:MAX_HULL_DIRECTIONS]
            directions.append(normals[order])
        except QhullError:
            pass
    directions = np.concatenate(directions, axis=0)
    return directions / np.linalg.norm(directions, axis=1, keepdims=True)


def fit_min_volume_box_3d(points: np.ndarray) -> OrientedBox:
    """Approximate minimum-volume box of (N, 3) points in any orientation.

    For each candidate axis (PCA, table axes, hull face normals) the points are projected onto
    the orthogonal plane and the minimum-area rectangle there closes the box; the smallest
    volume wins (exact when a box face is flush with a hull face, the usual case).
    """
    points = check_points(points)
    hull_points = points
    if len(points) >= 4:
        try:
            hull_points = points[ConvexHull(points).vertices]
        except QhullError:
            pass
    best = None
    for axis in candidate_directions(points):
        helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
        e1 = np.cross(axis, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        local = hull_points @ np.stack([e1, e2], axis=1)
        angle, centre_2d, sizes = fit_min_area_rectangle(local)
        height = hull_points @ axis
        extent_axis = max(float(np.ptp(height)), MIN_EXTENT_M)
        volume = float(np.prod(sizes)) * extent_axis
        if best is None or volume < best[0] - 1e-15:
            c, s = np.cos(angle), np.sin(angle)
            u = c * e1 + s * e2
            v = -s * e1 + c * e2
            centre = (centre_2d[0] * e1 + centre_2d[1] * e2
                      + 0.5 * (height.min() + height.max()) * axis)
            best = (volume, np.stack([u, v, axis], axis=1), np.array([*sizes, extent_axis]),
                    centre)
    rotation, extents = canonicalize_axes(best[1], best[2])
    return OrientedBox(center=best[3], rotation=rotation, extents=extents)
