"""Split the points above the table into objects, so that touching objects come apart.

Graph: each point is linked to its image-grid neighbours (8-neighbourhood plus 2-pixel steps,
which bridge single missing depth pixels). An edge is cut when
  * d3 / cluster_distance_m + colour_weight * drgb / RGB_UNIT > 1, with d3 the 3D distance in
    metres and drgb the Euclidean RGB distance (channels in [0, 1]): a colour step of RGB_UNIT
    spends colour_weight of the distance budget (default: a pure colour edge cuts at
    drgb > 0.83, e.g. red against blue), or
  * the normals differ by more than normal_break_deg at a concave crease (where one object
    meets another or the table; convex creases are box edges and stay joined, as in LCCP).
Connected components follow. Over-segmentation guard: a tiny component joined to a large one by
colour-only cuts (geometrically continuous) is a decal or highlight and is merged into the
neighbour closest in mean colour.
Noise rule: a component is dropped when it occupies fewer than min_object_points voxels of
voxel_size_m (a depth-independent measure of visible area: 150 x 4 mm x 4 mm = 24 cm^2), when
its largest extent is below min_object_size_m (both after trimming the skirt, see
trim_skirt), when it rises less than FLAT_HEIGHT_M above the table (sensor ripple of the table
itself), or when its median xy lies outside the convex hull of the table inliers.
"""
from __future__ import annotations

import numpy as np
import open3d as o3d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError

from real2sim.config import PerceptionConfig
from real2sim.perception.denoise import voxelize_points
from real2sim.types import RGBDFrame, TablePlane

RGB_UNIT = 0.5  # RGB distance that weighs like colour_weight x cluster_distance_m
GRID_OFFSETS = ((0, 1), (1, 0), (1, 1), (1, -1), (0, 2), (2, 0), (2, 2), (2, -2))
EXTENT_MARGIN_M = 0.03  # objects may overhang the observed table extent this much
FLAT_HEIGHT_M = 0.012  # components lower than this above the table are table ripple
TABLE_NOISE_SIGMAS = 4.0  # points within this many table-noise sigmas of z = 0 are table
NORMAL_NEIGHBOURS = 10  # open3d normal estimation neighbours (small keeps creases sharp)
SKIRT_BAND_M = 0.025  # base band where table ripple and depth-edge bleeding join objects
SKIRT_MARGIN_M = 0.005  # base points this far outside the body's footprint are a skirt
MERGE_PASSES = 3


def estimate_table_noise(points_table: np.ndarray, cfg: PerceptionConfig) -> float:
    """Robust std (MAD) of the heights of the table inliers, metres."""
    z = points_table[np.abs(points_table[:, 2]) < cfg.plane_distance_m, 2]
    if len(z) < 10:
        return 0.0
    return float(1.4826 * np.median(np.abs(z - np.median(z))))


def select_above_table(points_table: np.ndarray, table: TablePlane, cfg: PerceptionConfig
                       ) -> np.ndarray:
    """Indices (ascending) of points between the height limits and over the table's extent.

    The lower limit is above_table_min_m, raised to TABLE_NOISE_SIGMAS table-noise sigmas on
    noisy sensors (dark tables on RealSense ripple by several millimetres).
    """
    xmin, xmax, ymin, ymax = table.extent_table
    z = points_table[:, 2]
    x, y = points_table[:, 0], points_table[:, 1]
    noise_m = estimate_table_noise(points_table, cfg)
    z_min = max(cfg.above_table_min_m, TABLE_NOISE_SIGMAS * noise_m)
    keep = (z >= z_min) & (z <= cfg.above_table_max_m)
    keep &= (x >= xmin - EXTENT_MARGIN_M) & (x <= xmax + EXTENT_MARGIN_M)
    keep &= (y >= ymin - EXTENT_MARGIN_M) & (y <= ymax + EXTENT_MARGIN_M)
    return np.flatnonzero(keep)


def build_grid_edges(pixel_indices: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(E, 2) int64 pairs of positions into pixel_indices that are image-grid neighbours."""
    h, w = shape
    position = np.full(h * w, -1, np.int64)
    position[pixel_indices] = np.arange(len(pixel_indices))
    position = position.reshape(h, w)
    edges = []
    for dr, dc in GRID_OFFSETS:  # pixel (r, c) links to (r + dr, c + dc)
        c0, c1 = max(0, -dc), w - max(0, dc)
        a = position[0:h - dr, c0:c1]
        b = position[dr:h, c0 + dc:c1 + dc]
        both = (a >= 0) & (b >= 0)
        edges.append(np.stack([a[both], b[both]], axis=1))
    return np.concatenate(edges, axis=0) if edges else np.zeros((0, 2), np.int64)


def estimate_normals(points_table: np.ndarray, camera_table: np.ndarray) -> np.ndarray:
    """(N, 3) unit normals oriented towards the camera centre camera_table (3,)."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points_table))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(NORMAL_NEIGHBOURS))
    normals = np.asarray(pcd.normals).copy()
    flip = np.einsum("ij,ij->i", normals, camera_table - points_table) < 0
    normals[flip] *= -1
    return normals


def classify_edges(points: np.ndarray, colors: np.ndarray, normals: np.ndarray,
                   edges: np.ndarray, cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """Returns keep (E,) bool and colour_only (E,) bool (cut by colour alone)."""
    i, j = edges[:, 0], edges[:, 1]
    delta = points[i] - points[j]
    d3 = np.linalg.norm(delta, axis=1)
    drgb = np.linalg.norm(colors[i] - colors[j], axis=1)
    geometric = d3 / cfg.cluster_distance_m
    colour_cut = geometric + cfg.colour_weight * drgb / RGB_UNIT > 1.0
    cos_break = np.cos(np.deg2rad(cfg.normal_break_deg))
    cos_angle = np.einsum("ij,ij->i", normals[i], normals[j])
    concave = np.einsum("ij,ij->i", normals[i] - normals[j], delta) < 0
    crease_cut = (cos_angle < cos_break) & concave
    geometric_cut = (geometric > 1.0) | crease_cut
    return ~(colour_cut | crease_cut), colour_cut & ~geometric_cut


def count_voxels(points: np.ndarray, voxel_size: float) -> int:
    """Number of distinct voxels occupied by (N, 3) points."""
    return int(voxelize_points(points, voxel_size)[0].shape[0]) if len(points) else 0


def is_object_sized(points: np.ndarray, cfg: PerceptionConfig) -> bool:
    """The documented noise rule on voxel count and largest extent (module docstring)."""
    if len(points) == 0 or count_voxels(points, cfg.voxel_size_m) < cfg.min_object_points:
        return False
    return float(np.max(np.ptp(points, axis=0))) >= cfg.min_object_size_m


def merge_tiny_components(labels: np.ndarray, points: np.ndarray, colors: np.ndarray,
                          edges: np.ndarray, colour_only: np.ndarray, cfg: PerceptionConfig
                          ) -> np.ndarray:
    """Merge tiny components into colour-only-cut neighbours; returns new (N,) labels."""
    labels = labels.copy()
    links = edges[colour_only]
    for _ in range(MERGE_PASSES):
        changed = False
        n_labels = labels.max() + 1
        sizes = np.bincount(labels, minlength=n_labels)
        means = np.stack([np.bincount(labels, colors[:, c], n_labels) for c in range(3)], 1)
        means /= np.maximum(sizes, 1)[:, None]
        a, b = labels[links[:, 0]], labels[links[:, 1]]
        pairs = np.unique(np.sort(np.stack([a, b], 1)[a != b], axis=1), axis=0)
        for comp in np.argsort(sizes, kind="stable"):
            if sizes[comp] == 0 or is_object_sized(points[labels == comp], cfg):
                continue
            touching = pairs[(pairs == comp).any(axis=1)]
            if len(touching) == 0:
                continue
            others = np.unique(touching[touching != comp])
            others = others[sizes[others] > 0]
            if len(others) == 0:
                continue
            target = others[np.argmin(np.linalg.norm(means[others] - means[comp], axis=1))]
            labels[labels == comp] = target
            sizes[target] += sizes[comp]
            sizes[comp] = 0
            pairs = np.where(pairs == comp, target, pairs)
            changed = True
        if not changed:
            break
    return labels


def trim_skirt(points_table: np.ndarray) -> np.ndarray:
    """(N,) bool keep-mask that drops an object's "skirt": points in the bottom SKIRT_BAND_M
    whose xy lies outside the footprint (convex hull + SKIRT_MARGIN_M) of the points above it.

    Noisy sensors ripple the table near an object and bleed the object's depth into the
    neighbouring table pixels; both join the object at its base and inflate its box. Objects
    lower than 2 x SKIRT_BAND_M are left untouched (their base band is the object).
    """
    keep = np.ones(len(points_table), bool)
    z = points_table[:, 2]
    body = z >= SKIRT_BAND_M
    if z.max() < 2 * SKIRT_BAND_M or body.sum() < 3:
        return keep
    try:
        hull = ConvexHull(points_table[body, :2])
    except QhullError:
        return keep
    base_xy = points_table[~body, :2]
    outside = np.any(base_xy @ hull.equations[:, :2].T + hull.equations[:, 2] > SKIRT_MARGIN_M,
                     axis=1)
    keep[np.flatnonzero(~body)[outside]] = False
    return keep


def table_footprint_hull(points_table: np.ndarray, cfg: PerceptionConfig) -> ConvexHull | None:
    """Convex hull of the xy of the table inliers (points within plane_distance_m of z = 0)."""
    on_table = points_table[np.abs(points_table[:, 2]) < cfg.plane_distance_m, :2]
    if len(on_table) < 3:
        return None
    on_table, _ = voxelize_points(np.c_[on_table, np.zeros(len(on_table))], 0.01)
    try:
        return ConvexHull(on_table[:, :2])
    except QhullError:
        return None


def is_over_table(points_table: np.ndarray, hull: ConvexHull | None) -> bool:
    """True when the median xy of the points lies inside the table hull (+ margin)."""
    if hull is None:
        return True
    centre = np.median(points_table[:, :2], axis=0)
    return bool(np.all(hull.equations[:, :2] @ centre + hull.equations[:, 2] <= EXTENT_MARGIN_M))


def segment_objects(points_table: np.ndarray, colors: np.ndarray, pixel_indices: np.ndarray,
                    table: TablePlane, frame: RGBDFrame, cfg: PerceptionConfig
                    ) -> list[np.ndarray]:
    """Instance segmentation of the points above the table.

    points_table: (N, 3) float, table frame (table z = 0), metres; colors (N, 3) in [0, 1];
    pixel_indices (N,) flat indices into the (H, W) image.
    Returns one int64 index array (ascending) into the inputs per object, ordered by their
    first index (deterministic).
    """
    selected = select_above_table(points_table, table, cfg)
    if len(selected) == 0:
        return []
    pts, cols = points_table[selected], colors[selected]
    edges = build_grid_edges(pixel_indices[selected], frame.depth_m.shape)
    normals = estimate_normals(pts, table.table_from_cam[:3, 3])
    keep, colour_only = classify_edges(pts, cols, normals, edges, cfg)
    kept = edges[keep]
    graph = coo_matrix((np.ones(len(kept)), (kept[:, 0], kept[:, 1])),
                       shape=(len(pts), len(pts)))
    _, labels = connected_components(graph, directed=False)
    labels = merge_tiny_components(labels, pts, cols, edges, colour_only, cfg)
    hull = table_footprint_hull(points_table, cfg)
    objects = []
    for comp in np.unique(labels):
        members = np.flatnonzero(labels == comp)
        members = members[trim_skirt(pts[members])]
        comp_points = pts[members]
        if not is_object_sized(comp_points, cfg):
            continue
        if comp_points[:, 2].max() < FLAT_HEIGHT_M or not is_over_table(comp_points, hull):
            continue
        objects.append(selected[members])
    objects.sort(key=lambda idx: int(idx[0]))
    return objects
