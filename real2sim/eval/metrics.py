"""Reconstruction, pose, detection and segmentation metrics against ground truth.

All points are (N, 3) float arrays in one common frame (the gt table frame in the runner),
metres. Meshes are trimesh.Trimesh. Oriented-box IoU lives in boxes3d.py.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.optimize import linear_sum_assignment
from scipy.spatial import ConvexHull, QhullError, cKDTree

from real2sim.errors import Real2SimError
# open3d loads on first use (native.load_open3d), keeping `import real2sim.eval` light; the
# runner imports it before any build so that coacd is never imported first (that breaks open3d)
from real2sim.native import load_open3d, raycasting_scene

# Cost standing in for "impossible" pairs: linear_sum_assignment rejects inf entries.
_BLOCKED_COST = 1e12


class MetricError(Real2SimError):
    """A metric got inputs it cannot score (empty point set, mismatched shapes, no volume)."""

    exit_code = 1


def _as_points(points: np.ndarray, what: str) -> np.ndarray:
    points = np.asarray(points, float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise MetricError(f"{what}: expected a non-empty (N, 3) point array, got shape "
                          f"{points.shape}; sample the mesh surface first")
    if not np.isfinite(points).all():
        raise MetricError(f"{what}: contains non-finite coordinates; drop invalid depth first")
    return points


def _as_mesh_list(mesh_or_parts, what: str) -> list[trimesh.Trimesh]:
    parts = [mesh_or_parts] if isinstance(mesh_or_parts, trimesh.Trimesh) else list(mesh_or_parts)
    parts = [p for p in parts if len(p.faces) > 0]
    if not parts:
        raise MetricError(f"{what}: no mesh with faces; the object has no geometry to score")
    return parts


def sample_surface_points(mesh_or_parts, count: int, seed: int) -> np.ndarray:
    """(count, 3) points drawn uniformly by area on the surface of a mesh or of the union of
    parts' surfaces (interior part faces included), seeded."""
    parts = _as_mesh_list(mesh_or_parts, "sample_surface_points")
    mesh = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
    points, _ = trimesh.sample.sample_surface(mesh, int(count), seed=int(seed))
    return np.asarray(points, float)


def distance_to_surface(points: np.ndarray, mesh_or_parts) -> np.ndarray:
    """(N,) exact distance, metres, of each point (N, 3) to the nearest triangle of a mesh or
    of any part (open3d RaycastingScene.compute_distance; memory O(N + F))."""
    points = _as_points(points, "distance_to_surface points")
    scene = raycasting_scene(_as_mesh_list(mesh_or_parts, "distance_to_surface mesh"))
    query = load_open3d().core.Tensor(points.astype(np.float32))
    return scene.compute_distance(query).numpy().astype(float)


def directed_hausdorff_mean(gt_points: np.ndarray, pred) -> float:
    """The paper's DHD: mean over ground-truth points of the distance to the prediction, metres.

    The paper writes a sum over A; we divide by |A| so scenes with different sample counts
    compare (its reported values, ~0.01 m, are means). Directed: imagined predicted surface far
    from any gt point costs nothing, missing surface costs its distance.

    gt_points: (N, 3).  pred: a trimesh.Trimesh (or list of them): exact point-to-triangle
    distance (distance_to_surface); or (M, 3) points: nearest neighbour by KD-tree.
    """
    gt_points = _as_points(gt_points, "directed_hausdorff_mean gt_points")
    if isinstance(pred, trimesh.Trimesh) or (
            isinstance(pred, (list, tuple)) and pred and isinstance(pred[0], trimesh.Trimesh)):
        return float(np.mean(distance_to_surface(gt_points, pred)))
    pred_points = _as_points(pred, "directed_hausdorff_mean pred points")
    distances, _ = cKDTree(pred_points).query(gt_points)
    return float(np.mean(distances))


def chamfer_distance(a_points: np.ndarray, b_points: np.ndarray) -> float:
    """Symmetric chamfer distance, metres: mean nearest distance a->b plus mean b->a (the sum of
    both directed means, distances not squared). a_points (N, 3), b_points (M, 3)."""
    a_points = _as_points(a_points, "chamfer_distance a_points")
    b_points = _as_points(b_points, "chamfer_distance b_points")
    a_to_b, _ = cKDTree(b_points).query(a_points)
    b_to_a, _ = cKDTree(a_points).query(b_points)
    return float(np.mean(a_to_b) + np.mean(b_to_a))


def _convex_inside(points: np.ndarray, part: trimesh.Trimesh) -> np.ndarray:
    """(N,) bool: inside the convex hull of `part`'s vertices, tested with its halfspaces."""
    try:
        hull = ConvexHull(np.asarray(part.vertices, float))
    except QhullError:
        return np.zeros(len(points), bool)  # a flat part has no volume
    # equations: (F, 4) with n . x + c <= 0 inside; a small tolerance keeps faces inside.
    return (points @ hull.equations[:, :3].T + hull.equations[:, 3] <= 1e-9).all(axis=1)


def inside_mesh(points: np.ndarray, mesh_or_parts, convex_parts: bool | None = None) -> np.ndarray:
    """(N,) bool: which points (N, 3) lie inside a watertight mesh or the union of parts.

    convex_parts: treat each part as convex and test halfspaces (fast, exact for CoACD hulls);
    None decides per part with trimesh's is_convex. Non-convex parts use open3d's ray-parity
    occupancy (3 ray directions, majority vote); trimesh's own ray test needs gigabytes of
    memory on a 16k-triangle scan.
    """
    o3d = load_open3d()

    points = np.asarray(points, float)
    inside = np.zeros(len(points), bool)
    for part in _as_mesh_list(mesh_or_parts, "inside_mesh"):
        convex = part.is_convex if convex_parts is None else convex_parts
        todo = ~inside
        if not todo.any():
            break
        if convex:
            inside[todo] = _convex_inside(points[todo], part)
            continue
        if not part.is_watertight:
            raise MetricError(
                "inside_mesh: a non-convex mesh is not watertight, so inside is undefined; "
                "repair it (trimesh.repair.fill_holes) or pass convex_parts=True")
        query = o3d.core.Tensor(points[todo].astype(np.float32))
        occupancy = raycasting_scene([part]).compute_occupancy(query, nsamples=3).numpy()
        inside[todo] = occupancy > 0.5
    return inside


def volumetric_iou(mesh_a_or_parts, mesh_b, n_samples: int = 20000, seed: int = 0,
                   convex_parts_a: bool | None = None) -> float:
    """IoU of two solids by seeded uniform sampling in their joint axis-aligned bounding box.

    mesh_a_or_parts: a watertight mesh or a list of (convex) parts whose union is the solid, e.g.
    an object's collision geometry.  mesh_b: a watertight mesh or parts (e.g. the gt mesh).
    Both in the same frame, metres. The standard error is about sqrt(IoU (1 - IoU) / n_inside).
    """
    if n_samples < 1:
        raise MetricError(f"volumetric_iou: n_samples={n_samples} must be >= 1")
    parts_a = _as_mesh_list(mesh_a_or_parts, "volumetric_iou mesh_a")
    parts_b = _as_mesh_list(mesh_b, "volumetric_iou mesh_b")
    bounds = np.array([p.bounds for p in parts_a + parts_b])  # (P, 2, 3)
    lo, hi = bounds[:, 0].min(axis=0), bounds[:, 1].max(axis=0)
    points = np.random.default_rng(seed).uniform(lo, hi, size=(int(n_samples), 3))
    in_a = inside_mesh(points, parts_a, convex_parts_a)
    in_b = inside_mesh(points, parts_b)
    union = np.count_nonzero(in_a | in_b)
    if union == 0:
        raise MetricError("volumetric_iou: no sample fell inside either solid; the meshes have "
                          "no volume or are not closed, or n_samples is far too small")
    return float(np.count_nonzero(in_a & in_b) / union)


@dataclass
class ObjectMatch:
    """Hungarian matching of predictions to ground truth.

    pairs: (K, 2) int rows (pred index, gt index), sorted by gt index.  costs: (K,) their costs.
    precision = K / n_pred, recall = K / n_gt (nan when the denominator is 0).
    """

    pairs: np.ndarray
    costs: np.ndarray
    n_pred: int
    n_gt: int

    @property
    def precision(self) -> float:
        return len(self.pairs) / self.n_pred if self.n_pred else float("nan")

    @property
    def recall(self) -> float:
        return len(self.pairs) / self.n_gt if self.n_gt else float("nan")

    def gt_for_pred(self) -> dict[int, int]:
        return {int(p): int(g) for p, g in self.pairs}

    def pred_for_gt(self) -> dict[int, int]:
        return {int(g): int(p) for p, g in self.pairs}


def match_objects(cost: np.ndarray, max_cost: float = np.inf) -> ObjectMatch:
    """Minimum-total-cost one-to-one assignment, then drop pairs costing more than `max_cost`.

    cost: (P, G) float, rows predictions, columns ground-truth objects; inf or nan forbids a
    pair. For IoU matching pass cost = 1 - iou and max_cost = 1 - min_iou.
    """
    cost = np.asarray(cost, float)
    if cost.ndim != 2:
        raise MetricError(f"match_objects: cost must be (P, G), got shape {cost.shape}")
    n_pred, n_gt = cost.shape
    empty = ObjectMatch(np.zeros((0, 2), int), np.zeros(0), n_pred, n_gt)
    if n_pred == 0 or n_gt == 0:
        return empty
    blocked = ~np.isfinite(cost)
    rows, cols = linear_sum_assignment(np.where(blocked, _BLOCKED_COST, cost))
    keep = ~blocked[rows, cols] & (cost[rows, cols] <= max_cost)
    rows, cols = rows[keep], cols[keep]
    order = np.argsort(cols, kind="stable")
    pairs = np.stack([rows[order], cols[order]], axis=1).astype(int)
    return ObjectMatch(pairs, cost[pairs[:, 0], pairs[:, 1]], n_pred, n_gt)


def mask_iou(mask_a: np.ndarray, mask_b: np.ndarray) -> float:
    """IoU of two (H, W) boolean masks; two empty masks give 1 (they agree)."""
    mask_a, mask_b = np.asarray(mask_a, bool), np.asarray(mask_b, bool)
    if mask_a.shape != mask_b.shape:
        raise MetricError(f"mask_iou: shapes {mask_a.shape} and {mask_b.shape} differ; compare "
                          "masks of the same image resolution")
    union = np.count_nonzero(mask_a | mask_b)
    return 1.0 if union == 0 else float(np.count_nonzero(mask_a & mask_b) / union)


def _pairs(n: np.ndarray) -> np.ndarray:
    """n choose 2, elementwise, as float64 (exact while n (n - 1) < 2**53)."""
    n = np.asarray(n, float)
    return n * (n - 1.0) / 2.0


def adjusted_rand_index(labels_true: np.ndarray, labels_pred: np.ndarray) -> float:
    """Adjusted Rand index (Hubert and Arabie 1985) of two labelings of the same items.

    labels_true, labels_pred: (N,) or (H, W) integer labels; the values are names only, so any
    relabelling scores the same. 1 for identical partitions, ~0 in expectation for independent
    random ones. When both are the trivial partition (one cluster, or all singletons) the index
    is undefined (0/0) and we return 1, as the partitions agree.
    """
    labels_true = np.asarray(labels_true).ravel()
    labels_pred = np.asarray(labels_pred).ravel()
    if labels_true.shape != labels_pred.shape:
        raise MetricError(f"adjusted_rand_index: {labels_true.shape} vs {labels_pred.shape} "
                          "labels; pass labels of the same pixels")
    n = len(labels_true)
    if n < 2:
        return 1.0
    _, true_ids = np.unique(labels_true, return_inverse=True)
    _, pred_ids = np.unique(labels_pred, return_inverse=True)
    contingency = np.zeros((true_ids.max() + 1, pred_ids.max() + 1), np.int64)  # (T, P)
    np.add.at(contingency, (true_ids, pred_ids), 1)
    index = _pairs(contingency).sum()
    sum_true = _pairs(contingency.sum(axis=1)).sum()
    sum_pred = _pairs(contingency.sum(axis=0)).sum()
    expected = sum_true * sum_pred / _pairs(n)
    max_index = (sum_true + sum_pred) / 2.0
    if np.isclose(max_index, expected):
        return 1.0
    return float((index - expected) / (max_index - expected))
