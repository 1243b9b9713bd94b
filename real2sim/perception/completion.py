"""Training-free shape completion on a voxel grid in each object's box frame.

Geometric completion (the DreamUp3D idea without the network): a voxel the input camera saw
through (its pixel's depth lies clearly beyond it) is free; a voxel holding observed points is
occupied; every other voxel inside the box and above the table is hidden behind the observed
surface and is filled, because objects are solid and rest on the table.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from real2sim.config import PerceptionConfig
from real2sim.perception.backproject import project_points
from real2sim.perception.denoise import voxelize_points
from real2sim.transforms import transform_points
from real2sim.types import OccupancyGrid, OrientedBox, RGBDFrame, TablePlane

MARGIN_VOXELS = 1  # empty voxels around the box so marching cubes closes the surface
MAX_VOXELS = 96 ** 3  # larger boxes get coarser voxels rather than unbounded memory
FREE_MARGIN_VOXELS = 1.0  # depth must lie this many voxels beyond a voxel to call it free


def build_box_grid(box: OrientedBox, voxel_size: float) -> tuple[tuple[int, int, int],
                                                                  np.ndarray, float]:
    """Grid covering the box plus MARGIN_VOXELS, centred on the box (mirror-symmetric).

    Returns (shape (Gx, Gy, Gz), origin_box (3,), voxel_size) with voxel_size possibly enlarged
    so that Gx*Gy*Gz <= MAX_VOXELS.
    """
    extents = np.asarray(box.extents, dtype=np.float64)
    while True:
        shape = np.ceil(extents / voxel_size).astype(np.int64) + 2 * MARGIN_VOXELS
        if np.prod(shape) <= MAX_VOXELS:
            break
        voxel_size *= 1.25
    origin_box = -(shape - 1) / 2.0 * voxel_size
    return tuple(int(g) for g in shape), origin_box, float(voxel_size)


def voxelize_observed(points_box: np.ndarray, shape: tuple[int, int, int],
                      origin_box: np.ndarray, voxel_size: float) -> np.ndarray:
    """(Gx, Gy, Gz) bool, True where a voxel holds at least one of the (N, 3) box-frame points."""
    occupied = np.zeros(shape, bool)
    idx = np.round((points_box - origin_box) / voxel_size).astype(np.int64)
    inside = np.all((idx >= 0) & (idx < np.array(shape)), axis=1)
    occupied[tuple(idx[inside].T)] = True
    return occupied


def to_box_frame(points_table: np.ndarray, box: OrientedBox) -> np.ndarray:
    """(N, 3) table-frame points -> box frame."""
    return (points_table - box.center) @ box.rotation


def mirror_union(mask: np.ndarray) -> np.ndarray:
    """True where the mask or one of its mirror images about the x/y mid-planes is True."""
    return mask | mask[::-1] | mask[:, ::-1] | mask[::-1, ::-1]


def seen_free(points_table: np.ndarray, table: TablePlane, frame: RGBDFrame,
              voxel_size: float) -> np.ndarray:
    """(N,) bool: the input camera saw through these table-frame points (its pixel's depth
    lies FREE_MARGIN_VOXELS voxels beyond them), so no object fills them."""
    centers_cam = transform_points(np.linalg.inv(table.table_from_cam), points_table)
    u, v = project_points(centers_cam, frame)
    h, w = frame.depth_m.shape
    in_image = np.isfinite(u) & (u > -0.5) & (u < w - 0.5) & (v > -0.5) & (v < h - 0.5)
    depth_at = np.zeros(len(u))
    rows = np.round(v[in_image]).astype(np.int64)
    cols = np.round(u[in_image]).astype(np.int64)
    depth_at[in_image] = frame.depth_m[rows, cols]
    return in_image & (depth_at > 0) & (
        depth_at > centers_cam[:, 2] + FREE_MARGIN_VOXELS * voxel_size)


def complete_geometric(points_table: np.ndarray, box: OrientedBox, table: TablePlane,
                       frame: RGBDFrame, cfg: PerceptionConfig) -> OccupancyGrid:
    """Occupancy of one object from its observed points and the camera's free space.

    points_table: (N, 3) the object's observed points, table frame, metres.
    box: its box (table frame).  table.table_from_cam gives the camera pose.
    With cfg.mirror_symmetry, mirror images of observed voxels are filled too and a hidden
    voxel whose mirror image was seen free is emptied (unless observed), which carves the
    unseen back corners of round objects.
    Returns occupancy in {0, 1} (float32) on the box grid.
    """
    shape, origin_box, voxel_size = build_box_grid(box, cfg.completion_voxel_m)
    grid = OccupancyGrid(np.zeros(shape, np.float32), origin_box, voxel_size)
    centers_box = grid.centers_box()
    centers_table = centers_box @ box.rotation.T + box.center
    free = seen_free(centers_table, table, frame, voxel_size).reshape(shape)
    observed = voxelize_observed(to_box_frame(points_table, box), shape, origin_box, voxel_size)
    half = np.asarray(box.extents) / 2 + 1e-9
    in_box = np.all(np.abs(centers_box) <= half, axis=1).reshape(shape)
    above_table = (centers_table[:, 2] >= 0).reshape(shape)
    hidden = in_box & above_table & ~free & ~observed
    if cfg.mirror_symmetry:
        mirrored_observed = mirror_union(observed) & in_box & above_table
        filled = observed | (mirrored_observed & ~free) | (hidden & ~mirror_union(free))
    else:
        filled = observed | hidden
    grid.occupancy[:] = filled
    return grid


def complete_observed_only(points_table: np.ndarray, box: OrientedBox,
                           cfg: PerceptionConfig) -> OccupancyGrid:
    """ObPose-style occupancy: the convex hull of the observed points extruded down to the table.

    points_table: (N, 3) observed points, table frame.  Returns occupancy in {0, 1} (float32).
    Degenerate hulls (flat or collinear points) fall back to the observed voxels.
    """
    shape, origin_box, voxel_size = build_box_grid(box, cfg.completion_voxel_m)
    grid = OccupancyGrid(np.zeros(shape, np.float32), origin_box, voxel_size)
    on_table = np.c_[points_table[:, :2], np.zeros(len(points_table))]
    extruded_box = to_box_frame(np.vstack([points_table, on_table]), box)
    filled = voxelize_observed(to_box_frame(points_table, box), shape, origin_box, voxel_size)
    try:
        # voxel centroids change the hull by < half a voxel but cut its facets (and time) a lot
        hull = ConvexHull(voxelize_points(extruded_box, voxel_size)[0])
        centers = grid.centers_box()
        # half a voxel of slack keeps thin walls of the hull
        inside = np.all(centers @ hull.equations[:, :3].T + hull.equations[:, 3]
                        <= 0.5 * voxel_size, axis=1)
        filled |= inside.reshape(shape)
    except QhullError:
        pass
    grid.occupancy[:] = filled
    return grid


def occupied_points_table(grid: OccupancyGrid, box: OrientedBox, iso_level: float = 0.5
                          ) -> np.ndarray:
    """(M, 3) table-frame centres of the voxels with occupancy > iso_level."""
    centers_box = grid.centers_box()[grid.occupancy.reshape(-1) > iso_level]
    return centers_box @ box.rotation.T + box.center
