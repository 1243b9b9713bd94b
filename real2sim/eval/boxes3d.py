"""Exact 3D IoU of oriented boxes, and the symmetric-object rule of the pose metric.

The intersection of two oriented boxes is a convex polyhedron: the 12 halfspaces of both boxes.
We find a point strictly inside both (the Chebyshev centre, one small linear program), intersect
the halfspaces with qhull and take the hull's volume. No sampling, so IoU is exact up to
floating point; disjoint or touching boxes give 0.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection
from scipy.spatial import QhullError

from real2sim.errors import Real2SimError
from real2sim.types import OrientedBox

# Depth of the deepest common interior point below which two boxes only touch (metres); qhull
# is unreliable on such slivers and their volume is negligible anyway.
_MIN_INTERIOR_DEPTH_M = 1e-9


class BoxMetricError(Real2SimError):
    """A box handed to a box metric is malformed (non-finite, non-positive size, bad rotation)."""

    exit_code = 1


def check_box(box: OrientedBox, what: str = "box") -> None:
    """Raise BoxMetricError unless `box` has finite centre (3,), rotation (3, 3) orthonormal and
    extents (3,) > 0."""
    center = np.asarray(box.center, float)
    rotation = np.asarray(box.rotation, float)
    extents = np.asarray(box.extents, float)
    if center.shape != (3,) or rotation.shape != (3, 3) or extents.shape != (3,):
        raise BoxMetricError(
            f"{what}: expected center (3,), rotation (3, 3), extents (3,), got "
            f"{center.shape}, {rotation.shape}, {extents.shape}; build it with OrientedBox")
    if not (np.isfinite(center).all() and np.isfinite(rotation).all()
            and np.isfinite(extents).all()):
        raise BoxMetricError(f"{what}: non-finite values; check the box fitter's input points")
    if (extents <= 0).any():
        raise BoxMetricError(
            f"{what}: extents {extents.tolist()} must all be > 0 metres; a flat box has no volume")
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-5):
        raise BoxMetricError(f"{what}: rotation is not orthonormal; re-orthonormalise it (SVD)")


def box_corners_table(box: OrientedBox) -> np.ndarray:
    """(8, 3) corners of `box` in the table frame, metres."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    corners_box = signs * (np.asarray(box.extents, float) / 2.0)
    return corners_box @ np.asarray(box.rotation, float).T + np.asarray(box.center, float)


def box_halfspaces(box: OrientedBox) -> np.ndarray:
    """(6, 4) halfspaces [n, c] with n . x + c <= 0 inside `box` (scipy's convention); n is the
    unit outward face normal in the table frame."""
    rotation = np.asarray(box.rotation, float)
    center = np.asarray(box.center, float)
    half = np.asarray(box.extents, float) / 2.0
    rows = []
    for axis in range(3):
        normal = rotation[:, axis]
        for sign in (1.0, -1.0):
            n = sign * normal
            rows.append(np.append(n, -(n @ center) - half[axis]))
    return np.array(rows)


def _deepest_common_point(halfspaces: np.ndarray) -> tuple[np.ndarray, float]:
    """Chebyshev centre of the polyhedron {x: A x + c <= 0} with unit-normal rows: maximise the
    depth t subject to A x + t <= -c. Returns (point (3,), depth t in metres)."""
    normals, offsets = halfspaces[:, :3], halfspaces[:, 3]
    a_ub = np.hstack([normals, np.ones((len(normals), 1))])
    # The depth is bounded by half the smallest box extent, so the LP is never unbounded.
    res = linprog(c=[0.0, 0.0, 0.0, -1.0], A_ub=a_ub, b_ub=-offsets,
                  bounds=[(None, None)] * 3 + [(None, None)], method="highs")
    if res.status != 0:
        return np.zeros(3), -np.inf
    return res.x[:3], float(res.x[3])


def box_intersection_volume(box_a: OrientedBox, box_b: OrientedBox) -> float:
    """Volume (m^3) of the intersection of two oriented boxes; 0 when they do not overlap."""
    halfspaces = np.vstack([box_halfspaces(box_a), box_halfspaces(box_b)])
    point, depth = _deepest_common_point(halfspaces)
    if depth <= _MIN_INTERIOR_DEPTH_M:
        return 0.0
    try:
        vertices = HalfspaceIntersection(halfspaces, point).intersections
        return float(ConvexHull(vertices).volume)
    except QhullError:
        # Only a numerically flat overlap reaches here (depth checked above).
        return 0.0


def box_iou_3d(box_a: OrientedBox, box_b: OrientedBox) -> float:
    """Exact IoU in [0, 1] of two oriented boxes (table frame)."""
    check_box(box_a, "box_a")
    check_box(box_b, "box_b")
    inter = box_intersection_volume(box_a, box_b)
    union = box_a.volume() + box_b.volume() - inter
    return float(np.clip(inter / union, 0.0, 1.0))


def refit_box_in_axes(points_table: np.ndarray, rotation: np.ndarray) -> OrientedBox:
    """The smallest box with the given axes that holds the points.

    points_table: (N, 3) metres, N >= 1.  rotation: (3, 3) table_from_box axes to use.
    """
    points_table = np.asarray(points_table, float).reshape(-1, 3)
    if len(points_table) == 0:
        raise BoxMetricError("refit_box_in_axes: no points; pass the object's points or corners")
    rotation = np.asarray(rotation, float)
    points_box = points_table @ rotation  # (N, 3) coordinates along the given axes
    lo, hi = points_box.min(axis=0), points_box.max(axis=0)
    extents = np.maximum(hi - lo, 1e-9)
    center = rotation @ ((lo + hi) / 2.0)
    return OrientedBox(center=center, rotation=rotation.copy(), extents=extents)


def symmetric_box_iou(pred: OrientedBox, gt: OrientedBox, pred_points: np.ndarray | None = None,
                      gt_points: np.ndarray | None = None) -> float:
    """Box IoU that forgives the orientation ambiguity of symmetric objects.

    Besides the plain IoU, the prediction is refit in the gt box's axes (over `pred_points` when
    given, else over the predicted box's corners) and compared with the gt box, and the gt is
    refit in the predicted axes (over `gt_points`, else its corners) and compared with the
    predicted box; the best of the three counts. A cylinder's box spun about the cylinder axis
    then scores 1 when its points are given. With corners only, a spun box grows when refit, so
    a genuinely wrong orientation of a box-shaped object is still penalised.

    pred_points, gt_points: (N, 3) table-frame surface points of the object, metres, or None.
    Apply this rule only to objects whose ground truth is symmetric (scene.json "symmetry"): with
    points given, refitting in the gt axes also hides orientation errors of asymmetric objects.
    """
    plain = box_iou_3d(pred, gt)
    pred_src = box_corners_table(pred) if pred_points is None else pred_points
    gt_src = box_corners_table(gt) if gt_points is None else gt_points
    pred_in_gt_axes = refit_box_in_axes(pred_src, gt.rotation)
    gt_in_pred_axes = refit_box_in_axes(gt_src, pred.rotation)
    return max(plain, box_iou_3d(pred_in_gt_axes, gt), box_iou_3d(pred, gt_in_pred_axes))


UPRIGHT_COS = float(np.cos(np.radians(1.0)))  # a box axis this close to table z is its up axis
MIN_YAW_ASPECT = 1.2  # a footprint squarer than this has no yaw worth scoring (90 deg turns)


def _long_horizontal_axis(box: OrientedBox) -> tuple[np.ndarray, float] | None:
    """(the longer horizontal axis (2,), long / short footprint edge) of an upright box; None
    when no box axis is within 1 deg of the table normal."""
    rotation, extents = np.asarray(box.rotation, float), np.asarray(box.extents, float)
    up = box.up_axis(UPRIGHT_COS)
    if up is None:
        return None
    a, b = (i for i in range(3) if i != up)
    long_, short = (a, b) if extents[a] >= extents[b] else (b, a)
    return rotation[:2, long_], float(extents[long_] / max(extents[short], 1e-9))


def upright_yaw_error_deg(pred: OrientedBox, gt: OrientedBox) -> float | None:
    """Angle, 0-90 deg, between the longer footprint edges of two upright boxes (a rectangle
    turned 180 deg is the same box); None when either box is not upright or the gt footprint
    is nearly square (long / short < MIN_YAW_ASPECT), where the yaw is not defined."""
    pred_axis, gt_axis = _long_horizontal_axis(pred), _long_horizontal_axis(gt)
    if pred_axis is None or gt_axis is None or gt_axis[1] < MIN_YAW_ASPECT:
        return None
    (p, _), (g, _) = pred_axis, gt_axis
    cos = abs(float(p @ g)) / max(float(np.linalg.norm(p) * np.linalg.norm(g)), 1e-12)
    return float(np.degrees(np.arccos(np.clip(cos, 0.0, 1.0))))
