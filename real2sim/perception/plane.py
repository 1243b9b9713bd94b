"""Find the table among the planes of a scene and build the table frame it defines.

Table frame (docs/architecture.md): z along the table normal towards the camera, origin where
the optical axis meets the table, x along the camera's x projected on the table.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from real2sim.config import PerceptionConfig
from real2sim.errors import PerceptionError
from real2sim.perception.backproject import project_points
from real2sim.perception.denoise import voxelize_points
from real2sim.transforms import transform_points
from real2sim.types import RGBDFrame, TablePlane

CENTRE_SIGMA = 0.5  # std of the centrality weight, in half image diagonals
MIN_VIEW_DOT = 0.05  # the camera must see the plane's front side (not edge-on)
PARALLEL_AXIS_NZ = 0.05  # optical axis this close to parallel: use the inlier centroid instead
MAX_AXIS_HIT_M = 10.0  # an axis hit further away than this is not a useful origin
BELOW_MIN_M = 0.02  # points further behind a candidate plane than this lie under it
BELOW_MAX_M = 0.3  # and nearer than this (a floor seen past the table's edge is further)
MAX_RANSAC_POINTS = 20000  # RANSAC sees an even stride of the voxels; refinement sees all


def fit_plane_lstsq(points: np.ndarray) -> np.ndarray:
    """Least-squares plane through (N, 3) points: (4,) a, b, c, d with unit normal, d >= 0 (so
    the normal points towards the origin side, i.e. the camera for camera-frame points)."""
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    normal = vt[2]
    d = -float(normal @ centroid)
    if d < 0:
        normal, d = -normal, -d
    return np.array([*normal, d])


RANSAC_CHUNK = 64  # candidate planes scored at once: (N, 64) distances, ~10 MB at N = 20000


def fit_plane_ransac(points: np.ndarray, distance_m: float, iterations: int,
                     rng: np.random.Generator | int | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The plane holding most of (N, 3) points (N >= 3), by RANSAC on 3-point samples.

    Returns plane (4,) a, b, c, d (unit normal, either sign) and inlier_ids (I,) int64 indices
    of the points within distance_m of it. rng: a numpy Generator (fit_support_plane draws all
    its candidates from one) or a seed. Our own numpy RANSAC rather than open3d's
    segment_plane: that one runs its iterations on several threads and, seeded or not, may
    return another plane from run to run, which made whole builds differ. Ties go to the
    first sample drawn. The one RANSAC plane of the project: also the training data's
    table-height estimate (train/data.py).
    """
    pts = np.asarray(points, dtype=np.float64)
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    a, b, c = (pts[i] for i in rng.integers(0, len(pts), size=(3, iterations)))
    normals = np.cross(b - a, c - a)  # (iterations, 3)
    length = np.linalg.norm(normals, axis=1)
    valid = length > 1e-12  # a repeated or collinear sample spans no plane
    normals[valid] /= length[valid, None]
    offsets = -np.einsum("ij,ij->i", normals, a)
    best, best_count = 0, -1
    for start in range(0, iterations, RANSAC_CHUNK):
        sl = slice(start, start + RANSAC_CHUNK)
        counts = (np.abs(pts @ normals[sl].T + offsets[sl]) < distance_m).sum(axis=0)
        counts[~valid[sl]] = -1
        k = int(np.argmax(counts))
        if counts[k] > best_count:
            best, best_count = start + k, int(counts[k])
    plane = np.array([*normals[best], offsets[best]])
    inlier_ids = np.flatnonzero(np.abs(pts @ plane[:3] + plane[3]) < distance_m)
    return plane, inlier_ids.astype(np.int64)


def plane_pixels(on_plane: np.ndarray, points_cam: np.ndarray, frame: RGBDFrame
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(H, W) bool image of the (N,) inlier mask's points, closed by a 3 x 3 square (bridges
    thin gaps left by noise and object edges), and the row, col of each inlier."""
    k = frame.intrinsics
    u, v = project_points(points_cam[on_plane], frame)
    col = np.clip(np.round(u).astype(np.int64), 0, k.width - 1)
    row = np.clip(np.round(v).astype(np.int64), 0, k.height - 1)
    mask = np.zeros((k.height, k.width), bool)
    mask[row, col] = True
    return close_3x3(mask), row, col


def _grow_3x3(mask: np.ndarray, keep: bool) -> np.ndarray:
    """3 x 3 square dilation (keep=False: OR) or erosion (keep=True: AND) of an (H, W) bool
    image, in two separable passes over shifted views; outside the image counts as False."""
    combine = np.logical_and if keep else np.logical_or
    out = mask.copy()
    for axis in (0, 1):
        src = out.copy()
        lead = [slice(None)] * 2
        lag = [slice(None)] * 2
        lead[axis], lag[axis] = slice(1, None), slice(None, -1)
        combine(out[tuple(lag)], src[tuple(lead)], out=out[tuple(lag)])  # neighbour after
        combine(out[tuple(lead)], src[tuple(lag)], out=out[tuple(lead)])  # neighbour before
        if keep:  # the outside neighbour of the first and last row/column is False
            edge = [slice(None)] * 2
            for end in (0, -1):
                edge[axis] = end
                out[tuple(edge)] = False
    return out


def close_3x3(mask: np.ndarray) -> np.ndarray:
    """ndimage.binary_closing(mask, np.ones((3, 3))) (border value 0), the same pixels in a
    tenth of the time: the table mask is closed up to seven times a build (22 ms each)."""
    return _grow_3x3(_grow_3x3(mask, keep=False), keep=True)


def keep_largest_region(on_plane: np.ndarray, points_cam: np.ndarray, frame: RGBDFrame
                        ) -> np.ndarray:
    """Restrict an (N,) inlier mask to its largest 8-connected region in the image.

    Coplanar bits elsewhere (a chair seat at table height, a shelf) are not the table.
    """
    mask, row, col = plane_pixels(on_plane, points_cam, frame)
    regions, n_regions = ndimage.label(mask, np.ones((3, 3), bool))
    if n_regions <= 1:
        return on_plane
    sizes = np.bincount(regions.reshape(-1))[1:]
    largest = 1 + int(np.argmax(sizes))
    keep = on_plane.copy()
    keep[np.flatnonzero(on_plane)] = regions[row, col] == largest
    return keep


def score_candidate(plane_cam: np.ndarray, inlier_points: np.ndarray, frame: RGBDFrame,
                    heights: np.ndarray | None = None) -> float:
    """How table-like a candidate plane is (larger is better); 0 when it cannot be the table.

    Pure geometry, no image direction (any camera roll, any elevation down to straight down):
    the camera must see the plane's front side (the normal, oriented towards the camera,
    makes more than MIN_VIEW_DOT with the view ray to the plane's centroid), and the score
    is the plane's connected region weighted by centrality, a radial weight (so
    invariant to roll): the table fills the image centre, walls and floors the rim.
    Given heights (N,), the signed distances of all points to the plane (the camera side
    positive), the score is also multiplied by (1 - b)^2, b the share of them lying
    BELOW_MIN_M to BELOW_MAX_M behind the plane: the table holds things up, so
    little of the scene lies just under it. Seen close up, a book or a plate lying in a bin
    fills the image centre more than the table does, with the table and the bin's floor
    5-15 cm under it (b 0.25-0.34 in three of 200 synthetic scenes; correct tables reach
    0.14, with a floor in view beyond the table's edge).
    """
    normal = plane_cam[:3]
    centroid = inlier_points.mean(axis=0)
    view = float(-normal @ centroid / np.linalg.norm(centroid))
    if view < MIN_VIEW_DOT:
        return 0.0
    u, v = project_points(inlier_points, frame)
    k = frame.intrinsics
    half_diag = 0.5 * np.hypot(k.width, k.height)
    r = np.hypot(u - 0.5 * (k.width - 1), v - 0.5 * (k.height - 1)) / half_diag
    centrality = np.exp(-0.5 * (np.nan_to_num(r, nan=10.0) / CENTRE_SIGMA) ** 2)
    if heights is None or len(heights) == 0:
        return float(centrality.sum())
    below = float(np.mean((heights < -BELOW_MIN_M) & (heights > -BELOW_MAX_M)))
    return float(centrality.sum()) * (1.0 - below) ** 2


def build_table_from_cam(plane_cam: np.ndarray, inlier_centroid_cam: np.ndarray) -> np.ndarray:
    """(4, 4) table_from_cam for a table plane (unit normal towards the camera)."""
    normal, d = plane_cam[:3], plane_cam[3]
    t_axis = -d / normal[2] if abs(normal[2]) > PARALLEL_AXIS_NZ else np.inf
    if 0 < t_axis < MAX_AXIS_HIT_M:
        origin_cam = np.array([0.0, 0.0, t_axis])
    else:
        origin_cam = inlier_centroid_cam - (normal @ inlier_centroid_cam + d) * normal
    x_axis = np.array([1.0, 0.0, 0.0]) - normal[0] * normal
    if np.linalg.norm(x_axis) < 1e-6:  # camera x along the normal: fall back to camera y
        x_axis = np.array([0.0, 1.0, 0.0]) - normal[1] * normal
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(normal, x_axis)
    table_from_cam = np.eye(4)
    table_from_cam[:3, :3] = np.stack([x_axis, y_axis, normal])  # rows: table axes in camera
    table_from_cam[:3, 3] = -table_from_cam[:3, :3] @ origin_cam
    return table_from_cam


def fit_support_plane(points_cam: np.ndarray, colors: np.ndarray | None, frame: RGBDFrame,
                      cfg: PerceptionConfig) -> TablePlane:
    """RANSAC the support plane and return it with the table frame it defines.

    points_cam: (N, 3) float, camera frame, metres (denoised).  colors: (N, 3) or None
    (unused by the geometric test, accepted for a uniform stage signature).
    Tries up to cfg.plane_candidates planes, removing each one's inliers, and keeps the most
    table-like one holding >= cfg.min_table_fraction of the points; then refines it by least
    squares on its inliers at full resolution.
    """
    del colors
    n_total = len(points_cam)
    if n_total < 3:
        raise PerceptionError(f"no table plane found in depth: only {n_total} valid points; "
                              "check that the depth image is not empty and its unit is right "
                              "(--depth-scale).")
    remaining, _ = voxelize_points(points_cam, cfg.voxel_size_m)
    remaining = remaining[::max(1, -(-len(remaining) // MAX_RANSAC_POINTS))]
    rng = np.random.default_rng(cfg.seed)
    best, best_score, seen = None, 0.0, []
    for _ in range(cfg.plane_candidates):
        if len(remaining) < 3:
            break
        _, inlier_ids = fit_plane_ransac(remaining, cfg.plane_distance_m, cfg.plane_iterations,
                                         rng)
        if len(inlier_ids) < 3:
            break
        plane = fit_plane_lstsq(remaining[inlier_ids])
        heights = points_cam @ plane[:3] + plane[3]  # the camera side is positive
        on_plane = np.abs(heights) < cfg.plane_distance_m
        on_plane = keep_largest_region(on_plane, points_cam, frame) if on_plane.any() else on_plane
        # Share of ALL valid pixels, not of the denoised points: noise that denoising
        # thins to a few points must not pass as a table.
        fraction = on_plane.sum() / max(n_total, int(np.count_nonzero(frame.depth_m > 0)))
        score = score_candidate(plane, points_cam[on_plane], frame, heights) \
            if on_plane.sum() else 0.0
        seen.append(f"normal {np.round(plane[:3], 2).tolist()} share {fraction:.2f}")
        if fraction >= cfg.min_table_fraction and score > best_score:
            best, best_score = plane, score
        remaining = np.delete(remaining, inlier_ids, axis=0)
    if best is None:
        raise PerceptionError(
            "no table plane found in depth: planes tried: " + ("; ".join(seen) or "none") +
            f". The table must face the camera and hold >= {cfg.min_table_fraction:.0%} of the "
            "valid pixels; point the camera down at the table or lower "
            "perception.min_table_fraction / raise perception.plane_distance_m.")
    on_plane = np.abs(points_cam @ best[:3] + best[3]) < cfg.plane_distance_m
    plane_cam = fit_plane_lstsq(points_cam[keep_largest_region(on_plane, points_cam, frame)])
    on_plane = np.abs(points_cam @ plane_cam[:3] + plane_cam[3]) < cfg.plane_distance_m
    on_plane = keep_largest_region(on_plane, points_cam, frame)
    inliers_cam = points_cam[on_plane]
    residual = np.abs(inliers_cam @ plane_cam[:3] + plane_cam[3])
    table_from_cam = build_table_from_cam(plane_cam, inliers_cam.mean(axis=0))
    inliers_table = transform_points(table_from_cam, inliers_cam)
    lo = np.percentile(inliers_table[:, :2], 1, axis=0)
    hi = np.percentile(inliers_table[:, :2], 99, axis=0)
    return TablePlane(table_from_cam=table_from_cam,
                      extent_table=(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])),
                      plane_cam=plane_cam, inlier_count=int(on_plane.sum()),
                      support_mask=plane_pixels(on_plane, points_cam, frame)[0],
                      noise_m=(float(np.median(residual)), float(np.percentile(residual, 90))))

