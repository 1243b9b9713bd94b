"""Remove noisy depth points before plane fitting and segmentation.

The paper filters the raw cloud with DBSCAN; we run open3d's statistical outlier removal and a
DBSCAN noise test on voxel centroids (uniform density up to ~2.5 m for 4 mm voxels, so the
statistics do not punish far but valid surfaces) and map the verdict back to every point.
The DreamUp3D input keeps its own filter on a random subset (model/pointcloud.filter_dbscan),
identical at training and inference time, so the network sees the noise it was trained on.
"""
from __future__ import annotations

import numpy as np

from real2sim.config import PerceptionConfig
from real2sim.native import load_open3d

o3d = load_open3d()  # open3d without its visualisation stack (real2sim/native.py)

DBSCAN_EPS_VOXELS = 2.5  # neighbourhood radius in voxels; a flat surface has ~19 voxels in it
DBSCAN_MIN_POINTS = 4  # fewer neighbours than this: a flying pixel or far sensor noise


def voxelize_points(points: np.ndarray, voxel_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Group (N, 3) points into cubic voxels of edge `voxel_size` metres.

    Returns centroids (V, 3) float64 and voxel_of_point (N,) int64 in [0, V), voxels ordered by
    their integer key (deterministic, independent of point order).
    """
    keys = np.floor(points / voxel_size).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, voxel_of_point = np.unique(flat, return_inverse=True)
    voxel_of_point = voxel_of_point.reshape(-1)
    counts = np.bincount(voxel_of_point).astype(np.float64)
    centroids = np.stack([np.bincount(voxel_of_point, points[:, i]) for i in range(3)], 1)
    return centroids / counts[:, None], voxel_of_point


def count_voxels(points: np.ndarray, voxel_size: float) -> int:
    """Number of distinct voxels occupied by (N, 3) points."""
    return int(voxelize_points(points, voxel_size)[0].shape[0]) if len(points) else 0


def remove_outliers(points: np.ndarray, colors: np.ndarray, pixel_indices: np.ndarray,
                    cfg: PerceptionConfig
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Drop statistical outliers and DBSCAN noise.

    points: (N, 3) float, any metric frame.  colors: (N, 3) in [0, 1].  pixel_indices: (N,).
    Returns (points, colors, pixel_indices, kept) where kept: (M,) int64 ascending indices
    into the inputs of the points that survive. Deterministic (no random sampling).
    """
    if len(points) == 0:
        return points, colors, pixel_indices, np.zeros(0, np.int64)
    centroids, voxel_of_point = voxelize_points(points, cfg.voxel_size_m)
    keep_voxel = np.zeros(len(centroids), bool)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(centroids))
    if len(centroids) > cfg.outlier_neighbours:
        _, inlier_ids = pcd.remove_statistical_outlier(cfg.outlier_neighbours,
                                                       cfg.outlier_std_ratio)
        keep_voxel[np.asarray(inlier_ids, np.int64)] = True
    else:
        keep_voxel[:] = True
    labels = np.asarray(pcd.cluster_dbscan(eps=DBSCAN_EPS_VOXELS * cfg.voxel_size_m,
                                           min_points=DBSCAN_MIN_POINTS, print_progress=False))
    keep_voxel &= labels >= 0
    kept = np.flatnonzero(keep_voxel[voxel_of_point]).astype(np.int64)
    return points[kept], colors[kept], pixel_indices[kept], kept
