"""Input point-cloud preparation shared by training and inference: the DBSCAN noise filter,
the fixed-size random down-sampling and the workspace crop. Back-projection, the table plane
and transforms are perception's (perception/backproject.py, perception/plane.py).
"""
from __future__ import annotations

import numpy as np

from real2sim.errors import PerceptionError


def filter_dbscan(points: np.ndarray, eps_m: float, min_points: int) -> np.ndarray:
    """(N,) bool: which of (N, 3) points (metres) belong to a DBSCAN cluster (paper: DBSCAN
    removes the depth noise at object edges; isolated flying pixels end up as DBSCAN noise).

    A second DBSCAN on purpose: perception/denoise.remove_outliers filters every point of a
    frame through voxel centroids; the network's input is this filter on a random subset,
    the same at training and inference time, so the model sees the noise it was trained on.
    """
    from real2sim.native import load_open3d
    o3d = load_open3d()

    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    return np.asarray(pcd.cluster_dbscan(eps=eps_m, min_points=min_points)) >= 0


def sample_clean_points(points: np.ndarray, count: int, eps_m: float, min_points: int,
                        rng: np.random.Generator, oversample: int = 4) -> np.ndarray:
    """`count` indices (random order) of DBSCAN-clean points out of (N, 3) points.

    DBSCAN runs on a random subset of oversample x count points (a 300k-pixel frame would
    take seconds); eps_m must suit that subset's spacing (2 cm for 8k points on a tabletop).
    """
    cand = sample_fixed(min(len(points), oversample * count), len(points), rng)
    ok = cand[filter_dbscan(points[cand], eps_m, min_points)]
    if len(ok) < 16:
        raise PerceptionError(f"only {len(ok)} of {len(cand)} sampled points survive the "
                              "DBSCAN noise filter; the depth is mostly noise or empty")
    return ok[sample_fixed(count, len(ok), rng)]


def sample_fixed(count: int, total: int, rng: np.random.Generator) -> np.ndarray:
    """`count` random indices into `total` items in random order (with replacement only
    when there are fewer items); the random order is what KPBlock's strided pooling needs."""
    if total <= 0:
        raise PerceptionError("no valid points left to sample from; the depth image is empty "
                              "inside the workspace")
    return rng.permutation(total)[:count] if total >= count else rng.choice(total, count)


def crop_workspace(points_table: np.ndarray, half_m: float, top_m: float) -> np.ndarray:
    """(N,) bool: which of (N, 3) table-frame points (metres, table z = 0) lie inside
    |x|, |y| <= half_m and -0.05 <= z <= top_m."""
    return ((np.abs(points_table[:, 0]) <= half_m) & (np.abs(points_table[:, 1]) <= half_m)
            & (points_table[:, 2] >= -0.05) & (points_table[:, 2] <= top_m))
