"""Input point-cloud preparation shared by training and inference: back-projection, the
DBSCAN noise filter, a small RANSAC plane and the fixed-size random down-sampling.

Training data never goes through perception/, so the model keeps its own pinhole
back-projection here; the inference backend prefers perception's functions when present.
"""
from __future__ import annotations

import numpy as np

from real2sim.errors import PerceptionError
from real2sim.perception.plane import transform_points  # noqa: F401  (re-exported)
from real2sim.types import CameraIntrinsics


def backproject_pixels(depth_m: np.ndarray, intrinsics: CameraIntrinsics
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(P, 3) camera-frame points (metres) of the valid pixels and their (P,) flat indices."""
    h, w = depth_m.shape
    flat = np.flatnonzero(depth_m.reshape(-1) > 0)
    rows, cols = np.divmod(flat, w)
    z = depth_m.reshape(-1)[flat].astype(np.float64)
    x = (cols - intrinsics.cx) / intrinsics.fx * z
    y = (rows - intrinsics.cy) / intrinsics.fy * z
    return np.stack([x, y, z], axis=1), flat


def filter_dbscan(points: np.ndarray, eps_m: float, min_points: int) -> np.ndarray:
    """(P,) bool: points that belong to a DBSCAN cluster (paper: DBSCAN removes the depth
    noise at object edges; isolated flying pixels end up as DBSCAN noise)."""
    import open3d as o3d

    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    return np.asarray(pcd.cluster_dbscan(eps=eps_m, min_points=min_points)) >= 0


def sample_clean_points(points: np.ndarray, count: int, eps_m: float, min_points: int,
                        rng: np.random.Generator, oversample: int = 4) -> np.ndarray:
    """`count` indices (random order) of DBSCAN-clean points out of (P, 3) points.

    DBSCAN runs on a random subset of oversample x count points (a 300k-pixel frame would
    take seconds); eps_m must suit that subset's spacing (2 cm for 8k points on a tabletop).
    """
    cand = sample_fixed(min(len(points), oversample * count), len(points), rng)
    ok = cand[filter_dbscan(points[cand], eps_m, min_points)]
    if len(ok) < 16:
        raise PerceptionError(f"only {len(ok)} of {len(cand)} sampled points survive the "
                              "DBSCAN noise filter; the depth is mostly noise or empty")
    return ok[sample_fixed(count, len(ok), rng)]


def fit_plane_ransac(points: np.ndarray, distance_m: float, iterations: int,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Largest plane by RANSAC: returns (4,) a, b, c, d (unit normal, c >= 0) and (P,) inliers."""
    if len(points) < 3:
        raise PerceptionError(f"RANSAC plane: only {len(points)} points; need at least 3 "
                              "valid depth pixels (check the depth image)")
    best_count, best = -1, None
    for _ in range(iterations):
        p = points[rng.choice(len(points), 3, replace=False)]
        normal = np.cross(p[1] - p[0], p[2] - p[0])
        norm = np.linalg.norm(normal)
        if norm < 1e-9:
            continue
        normal /= norm
        d = -normal @ p[0]
        count = int((np.abs(points @ normal + d) < distance_m).sum())
        if count > best_count:
            best_count, best = count, np.append(normal, d)
    if best is None:
        raise PerceptionError("RANSAC plane: all samples were degenerate (collinear points)")
    if best[2] < 0:
        best = -best
    return best, np.abs(points @ best[:3] + best[3]) < distance_m


def sample_fixed(count: int, total: int, rng: np.random.Generator) -> np.ndarray:
    """`count` random indices into `total` items in random order (with replacement only
    when there are fewer items); the random order is what KPBlock's strided pooling needs."""
    if total <= 0:
        raise PerceptionError("no valid points left to sample from; the depth image is empty "
                              "inside the workspace")
    return rng.permutation(total)[:count] if total >= count else rng.choice(total, count)


def crop_workspace(points_world: np.ndarray, half_m: float, top_m: float) -> np.ndarray:
    """(P,) bool: inside |x|, |y| <= half_m and -0.05 <= z <= top_m (world, table z = 0)."""
    return ((np.abs(points_world[:, 0]) <= half_m) & (np.abs(points_world[:, 1]) <= half_m)
            & (points_world[:, 2] >= -0.05) & (points_world[:, 2] <= top_m))
