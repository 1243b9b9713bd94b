"""Split the points above the table into objects, so that touching objects come apart.

Graph: each point is linked to its image-grid neighbours (8-neighbourhood plus 2-pixel steps,
which bridge single missing depth pixels). An edge is cut when
  * d3 / cluster_distance_m + colour_weight * drgb / RGB_UNIT > 1, with d3 the 3D distance in
    metres and drgb the Euclidean RGB distance (channels in [0, 1]): a colour step of RGB_UNIT
    spends colour_weight of the distance budget (default: a pure colour edge cuts at
    drgb > 0.83, e.g. red against blue), or
  * their chroma (segment.chroma: RGB less its mean, over the mean plus CHROMA_DARK)
    differs by more than chroma_cut: black against red (drgb 0.72) passes the RGB budget
    and merged a black tool with the red book under it, while a shadow on one surface
    changes brightness, not chroma (both cuts are colour-only cuts for the joins below), or
  * the normals differ by more than normal_break_deg at a concave crease (where one object
    meets another or the table; convex creases are box edges and stay joined, as in LCCP).
Concave creases (perception/creases.py, LCCP-like on a wider baseline) split the graph
further where one object stands on another or meets a bin's floor; splits between parts that
both stand on the support, or where one part does not rest on top of the other, are undone.
Connected components follow. Over-segmentation guard: a tiny component joined to a large one by
colour-only cuts (geometrically continuous) is a decal or highlight and is merged into the
neighbour closest in mean colour. Learned joins then undo colour splits
(perception/colour_joins.py) and, with perception.depth_join, depth splits of one object
that hides part of itself (perception/depth_joins.py).
Thin objects: a point also counts as above the table when the mean height of its
THIN_WINDOW_PX x THIN_WINDOW_PX image window (heights clipped to +-z_min, so a tall neighbour
cannot lift the table next to it) is at least THIN_MIN_M: averaging 49 pixels lowers the
depth noise 7-fold, so a 5 mm object is seen even where single pixels are noisier than that.
A component lower than FLAT_HEIGHT_M is kept only when it steps up from the support: its
mean height exceeds that of a THIN_RING_PX ring of support pixels around it by THIN_STEP_M
(sensor ripple of the table rises gradually, an object's edge is a step). The tests that look
at a component's image neighbourhood, and their constants, are in perception/standing.py.
Noise rule: a component is dropped when it occupies fewer than min_object_points voxels of
voxel_size_m (a depth-independent measure of visible area: 150 x 4 mm x 4 mm = 24 cm^2), when
its largest extent is below min_object_size_m (both after trimming the skirt, see
trim_skirt), or when it is a low component without that step. A component with no other
component (of SPECK_POINTS or more) within ISOLATION_PX pixels in the image, depth holes
included, needs only min_isolated_object_points voxels (50 =
8 cm^2): a chess piece lying alone 1 m from the camera shows 10-14 cm^2, while the
fragments an over-segmented object leaves always touch the rest of it (on the issue-10
held-out scenes the one threshold of 60 for all raised recall 0.66 -> 0.74 but cut
precision 0.91 -> 0.83 and stability 93 -> 83 %: fragments became bodies). Such a small
component must stand on the support (its lowest points within support.CONTACT_M: a raised
piece of a larger object seen in part, completed down to the table, makes a thin slab that
falls over) and stand off it with a sharp rim (sharp_rim): its 2-pixel rim lies
SMALL_RIM_STEP_M above the support ring and at SMALL_RIM_SHARE of its own top. Solid objects
have a depth step at their outline (measured rims 0.7-0.9 of the top on rendered ones); the
swells of a rippling table that the lower bar alone let in rise gradually (0.16-0.3, about
2 mm, on the real ucn_demo_000004 capture). What remains is classified
against the support region by perception/support.py (objects, and excluded clusters with
their reason).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from real2sim.config import PerceptionConfig
from real2sim.errors import ConfigError
from real2sim.native import load_open3d
from real2sim.perception.colour_joins import join_colour_splits, learned_colour_judge
from real2sim.perception.depth_joins import (depth_step_edges, join_depth_splits,
                                             learned_depth_judge)
from real2sim.perception.container_floor import (clear_around, floor_extent, is_floor_piece,
                                                 is_wide_floor, objects_on_floor)
from real2sim.perception.crease_judge import load_crease_judge
from real2sim.perception.denoise import count_voxels
from real2sim.perception.dropout import join_within_regions
from real2sim.perception.holes import bridge_depth_holes
from real2sim.perception.creases import (attach_crease_points, build_grid_edges,
                                         crease_points, graph_components,
                                         hand_band_to_stacked, label_members,
                                         merge_grounded_parts)
from real2sim.perception.part_pairs import PartView
from real2sim.perception.regions import STRICT_COLOUR_FACTOR, join_regions, split_leaks
from real2sim.perception.rings import join_ring_arcs
from real2sim.perception.standing import sharp_rim, stands_alone, steps_up_from_support
from real2sim.perception.support import (CONTACT_M, LOW_PERCENTILE, STACK_GAP_M, hull_xy,
                                         classify_clusters, excluded_record,
                                         make_static_parts, support_outline)
from real2sim.types import ExcludedCluster, RGBDFrame, StaticPart, TablePlane

o3d = load_open3d()  # open3d without its visualisation stack (real2sim/native.py)

RGB_UNIT = 0.5  # RGB distance that weighs like colour_weight x cluster_distance_m
CHROMA_DARK = 0.1  # mean RGB that halves a pixel's chroma (segment.chroma)
EXTENT_MARGIN_M = 0.03  # objects may overhang the observed table extent this much
FLAT_HEIGHT_M = 0.012  # components lower than this must step up from the support
THIN_MIN_M = 0.004  # window-mean height that makes a point part of a thin object
THIN_WINDOW_PX = 7  # the averaging window, pixels
STRIPE_LINKS = 5  # colour-only grid edges that make two components border each other
STRIPE_RGB = 0.12  # mean colours this close (RGB in [0, 1]) repeat across a stripe
STRIPE_BEND_DEG = 30.0  # two stripes' mean normals differ by less than this
STRIPE_MIN_POINTS = 100  # smaller pieces are no stripes (specks join later, by size)
# A cluster rising towards the image border by more than this is an arm reaching in. On the
# 100 issue-10 held-out scenes the grippers rise 5-24 mm; the one object whose flat top the
# border cut rose 0.9 mm and was dropped when any rise counted.
BORDER_RISE_M = 0.003
TABLE_NOISE_SIGMAS = 4.0  # points within this many table-noise sigmas of z = 0 are table
INSIDE_GAP_M = 0.02  # a hollow object's inside comes this close to its outside (the rim)
INSIDE_TOP_M = 0.01  # and reaches the same top (the rim), within this
INSIDE_MIN_POINTS = 20  # points of the inside that close, at least
INSIDE_CHROMA = 0.08  # and the mean chromaticities of inside and outside differ less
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


def window_mean_heights(points_table: np.ndarray, pixel_indices: np.ndarray,
                        shape: tuple[int, int], clip_m: float) -> np.ndarray:
    """(N,) mean height (clipped to +-clip_m) over each point's THIN_WINDOW_PX image window,
    over the valid pixels in it."""
    height = np.zeros(shape[0] * shape[1], np.float32)
    count = np.zeros_like(height)
    height[pixel_indices] = np.clip(points_table[:, 2], -clip_m, clip_m)
    count[pixel_indices] = 1.0
    size = THIN_WINDOW_PX
    total = ndimage.uniform_filter(height.reshape(shape), size, mode="constant")
    valid = ndimage.uniform_filter(count.reshape(shape), size, mode="constant")
    return (total / np.maximum(valid, 1e-6)).reshape(-1)[pixel_indices]


def select_above_table(points_table: np.ndarray, table: TablePlane, cfg: PerceptionConfig,
                       pixel_indices: np.ndarray | None = None,
                       shape: tuple[int, int] | None = None) -> np.ndarray:
    """Indices (ascending) of points between the height limits and over the table's extent.

    The lower limit is above_table_min_m, raised to TABLE_NOISE_SIGMAS table-noise sigmas on
    noisy sensors (dark tables on RealSense ripple by several millimetres). With
    pixel_indices and the image shape, points of thin objects (module docstring) join.
    """
    xmin, xmax, ymin, ymax = table.extent_table
    z = points_table[:, 2]
    x, y = points_table[:, 0], points_table[:, 1]
    noise_m = estimate_table_noise(points_table, cfg)
    z_min = max(cfg.above_table_min_m, TABLE_NOISE_SIGMAS * noise_m)
    high = z >= z_min
    if pixel_indices is not None and shape is not None:
        high |= window_mean_heights(points_table, pixel_indices, shape, z_min) >= THIN_MIN_M
    keep = high & (z <= cfg.above_table_max_m)
    keep &= (x >= xmin - EXTENT_MARGIN_M) & (x <= xmax + EXTENT_MARGIN_M)
    keep &= (y >= ymin - EXTENT_MARGIN_M) & (y <= ymax + EXTENT_MARGIN_M)
    return np.flatnonzero(keep)


def estimate_normals(points_table: np.ndarray, camera_table: np.ndarray) -> np.ndarray:
    """(N, 3) unit normals oriented towards the camera centre camera_table (3,)."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points_table))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(NORMAL_NEIGHBOURS))
    normals = np.asarray(pcd.normals).copy()
    flip = np.einsum("ij,ij->i", normals, camera_table - points_table) < 0
    normals[flip] *= -1
    return normals


def colour_cut(geometric: np.ndarray, colors: np.ndarray, edges: np.ndarray,
               cfg: PerceptionConfig, colour_factor: float = 1.0) -> np.ndarray:
    """(E,) bool: the distance-and-colour budget of the module docstring is spent (the colour
    weighing colour_factor x cfg.colour_weight); geometric: (E,) 3D edge lengths over
    cfg.cluster_distance_m."""
    drgb = np.linalg.norm(colors[edges[:, 0]] - colors[edges[:, 1]], axis=1)
    spent = geometric + colour_factor * cfg.colour_weight * drgb / RGB_UNIT > 1.0
    if cfg.chroma_cut > 0:
        hue = chroma(colors)
        spent |= np.linalg.norm(hue[edges[:, 0]] - hue[edges[:, 1]], axis=1) \
            > cfg.chroma_cut / colour_factor
    return spent


def chroma(colors: np.ndarray) -> np.ndarray:
    """(N, 3) shading-free colour: each RGB minus its mean, over the mean plus CHROMA_DARK
    (a dark pixel's hue is noise, so it tends to grey instead of amplifying it)."""
    mean = colors.mean(axis=1, keepdims=True)
    return (colors - mean) / (mean + CHROMA_DARK)


def edge_lengths(points: np.ndarray, edges: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """(E,) 3D lengths of the grid edges over cfg.cluster_distance_m."""
    return np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1) \
        / cfg.cluster_distance_m


def classify_edges(points: np.ndarray, colors: np.ndarray, normals: np.ndarray,
                   edges: np.ndarray, cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """Returns keep (E,) bool and colour_only (E,) bool (cut by colour alone)."""
    i, j = edges[:, 0], edges[:, 1]
    delta = points[i] - points[j]
    geometric = np.linalg.norm(delta, axis=1) / cfg.cluster_distance_m
    spent = colour_cut(geometric, colors, edges, cfg)
    cos_break = np.cos(np.deg2rad(cfg.normal_break_deg))
    cos_angle = np.einsum("ij,ij->i", normals[i], normals[j])
    concave = np.einsum("ij,ij->i", normals[i] - normals[j], delta) < 0
    crease_cut = (cos_angle < cos_break) & concave
    geometric_cut = (geometric > 1.0) | crease_cut
    return ~(spent | crease_cut), spent & ~geometric_cut


def is_object_sized(points: np.ndarray, cfg: PerceptionConfig, min_voxels: int | None = None
                    ) -> bool:
    """The documented noise rule on voxel count and largest extent (module docstring);
    min_voxels: the count bar, default cfg.min_object_points (the lower bar of a component
    standing alone is cfg.min_isolated_object_points)."""
    min_voxels = cfg.min_object_points if min_voxels is None else min_voxels
    if len(points) == 0 or count_voxels(points, cfg.voxel_size_m) < min_voxels:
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
        # kept up to date through the merges: a mask over all points per component cost
        # O(points x components) (0.4 s on a clutter scene)
        members = label_members(labels, n_labels)
        for comp in np.argsort(sizes, kind="stable"):
            # fewer points than the voxel bar: not object-sized, no need to count voxels
            if sizes[comp] == 0 or (sizes[comp] >= cfg.min_object_points
                                    and is_object_sized(points[members[comp]], cfg)):
                continue
            touching = pairs[(pairs == comp).any(axis=1)]
            if len(touching) == 0:
                continue
            others = np.unique(touching[touching != comp])
            others = others[sizes[others] > 0]
            if len(others) == 0:
                continue
            target = others[np.argmin(np.linalg.norm(means[others] - means[comp], axis=1))]
            labels[members[comp]] = target
            members[target] = np.concatenate([members[target], members[comp]])
            members[comp] = members[comp][:0]
            sizes[target] += sizes[comp]
            sizes[comp] = 0
            pairs = np.where(pairs == comp, target, pairs)
            changed = True
        if not changed:
            break
    return labels


def merge_repeated_colours(labels: np.ndarray, colors: np.ndarray, normals: np.ndarray,
                           edges: np.ndarray, colour_only: np.ndarray) -> np.ndarray:
    """Join the stripes of one patterned surface; returns new (N,) labels.

    Components B, A and C where B borders both A and C along colour-only cuts (STRIPE_LINKS
    or more grid edges each: no depth step, no crease; mean normals of the two within
    STRIPE_BEND_DEG, so a wall's rim and its face do not count (per-point normals are too
    noisy on a 1280x720 sensor to tell); each of STRIPE_MIN_POINTS or more, so specks
    of noise at a bin's corners do not link its walls and floor), A and C have the same
    mean colour (within STRIPE_RGB), and A or C borders a further component D of B's colour are one
    surface printed in alternating colours (stripes), so the four join; union-find joins
    chains of them. Three pieces are not enough: an object lying on a uniform surface that
    it splits in two (a bin floor) has the same colour on both sides."""
    n = int(labels.max()) + 1
    sizes = np.bincount(labels, minlength=n)
    means = np.stack([np.bincount(labels, colors[:, c], n) for c in range(3)], 1)
    means /= np.maximum(sizes, 1)[:, None]
    facing = np.stack([np.bincount(labels, normals[:, c], n) for c in range(3)], 1)
    facing /= np.maximum(np.linalg.norm(facing, axis=1, keepdims=True), 1e-9)
    a, b = labels[edges[colour_only, 0]], labels[edges[colour_only, 1]]
    cross = a != b
    pairs, counts = np.unique(np.sort(np.stack([a[cross], b[cross]], 1), axis=1), axis=0,
                              return_counts=True)
    level = np.einsum("ij,ij->i", facing[pairs[:, 0]], facing[pairs[:, 1]]) \
        > np.cos(np.deg2rad(STRIPE_BEND_DEG))
    pairs = pairs[(counts >= STRIPE_LINKS) & level
                  & (sizes[pairs] >= STRIPE_MIN_POINTS).all(axis=1)]
    parent = np.arange(n)

    def root(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    def neighbours(k: int) -> np.ndarray:
        near = np.unique(pairs[(pairs == k).any(axis=1)])
        return near[near != k]

    def alike(k: int, others: np.ndarray) -> np.ndarray:
        return others[np.linalg.norm(means[others] - means[k], axis=1) < STRIPE_RGB]

    for middle in np.unique(pairs):
        sides = neighbours(middle)
        for i, first in enumerate(sides):
            for other in alike(first, sides[i + 1:]):
                # a fourth stripe of the middle's colour beyond a side: colours alternate
                beyond = np.setdiff1d(np.r_[neighbours(first), neighbours(other)], [middle])
                fourth = alike(middle, beyond)
                if len(fourth):
                    for k in (first, other, fourth[0]):
                        parent[root(k)] = root(middle)
    return np.array([root(k) for k in range(n)])[labels]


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


@dataclass
class Segmentation:
    """segment_scene's result. objects: one int64 index array (ascending) into the inputs
    per object, ordered by first index; object_flags: per object (perception/support.py);
    excluded: the clusters that are background, with their reason; statics: the background
    that holds objects up."""

    objects: list[np.ndarray]
    object_flags: list[list[str]] = field(default_factory=list)
    excluded: list[ExcludedCluster] = field(default_factory=list)
    statics: list[StaticPart] = field(default_factory=list)


def component_labels(pts: np.ndarray, cols: np.ndarray, pixels: np.ndarray, camera_table,
                     shape: tuple[int, int], cfg: PerceptionConfig,
                     edge_keep=None, crease_judge=None, colour_judge=None, no_depth=None,
                     depth_judge=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(labels (N,), normals (N, 3), grid edges (E, 2), their edge test keep (E,)) of the
    points above the table.
    edge_keep: optional further cue (model/segment_learned.LearnedEdgeCue):
    callable(pts, cols, normals, edges, geometric keep (E,), colour-only cut (E,),
    cluster_distance_m) -> (keep (E,) bool, use_creases); it replaces or amends the
    geometric edge test.
    crease_judge: callable(PartView, pairs (P, 2)) -> (P,) bool, the crease joins allowed
    (perception/crease_judge.py); None: the one cfg.crease_join names.
    colour_judge: callable(PartView, pairs (P, 2)) -> (P,) bool, the colour-split joins
    allowed (perception/colour_joins.py); None: the one cfg.colour_join names.
    no_depth: optional (H * W,) bool of the pixels without depth, across which pieces of
    one surface are joined (perception/holes.py).
    depth_judge: callable(PartView, pairs (P, 2)) -> (P,) bool, the depth-split joins
    allowed (perception/depth_joins.py); None: the one cfg.depth_join names."""
    edges = build_grid_edges(pixels, shape)
    normals = estimate_normals(pts, camera_table)
    keep, colour_only = classify_edges(pts, cols, normals, edges, cfg)
    use_creases = True
    if edge_keep is not None:
        keep, use_creases = edge_keep(pts, cols, normals, edges, keep, colour_only,
                                      cfg.cluster_distance_m)
    crease = crease_points(pts, normals, pixels, shape, cfg) if use_creases else \
        np.zeros(len(pts), bool)
    off_crease = ~crease[edges[:, 0]] & ~crease[edges[:, 1]]
    parts = graph_components(edges[keep & off_crease], len(pts))
    if cfg.split_leaks and edge_keep is None:  # learned cues have no colour test
        strict = keep & ~colour_cut(edge_lengths(pts, edges, cfg), cols, edges, cfg,
                                    STRICT_COLOUR_FACTOR)
        groups = join_regions(graph_components(edges[strict & off_crease], len(pts)),
                              edges[off_crease], keep[off_crease])
        parts = split_leaks(parts, groups, edges[off_crease], keep[off_crease],
                            lambda idx: is_object_sized(pts[idx], cfg))
    kept = edges[keep]
    parts = attach_crease_points(parts, crease, normals, kept)
    if cfg.crease_join not in ("rule", "learned"):
        raise ConfigError(f"perception.crease_join = {cfg.crease_join!r}; valid: rule, learned")
    if crease_judge is None and cfg.crease_join == "learned":
        crease_judge = load_crease_judge(cfg.crease_join_weights)
    judge = None if crease_judge is None else (lambda labelled, pairs: crease_judge(
        PartView(labelled, pts, cols, normals, kept, pixels), pairs))
    labels = merge_grounded_parts(parts, pts, kept, judge)
    labels = merge_repeated_colours(labels, cols, normals, edges, colour_only)
    if no_depth is not None:
        labels = bridge_depth_holes(labels, pts, cols, pixels, no_depth, shape)
    labels = merge_tiny_components(labels, pts, cols, edges, colour_only, cfg)
    colour_judge = _pair_judge(cfg, "colour_join", colour_judge, learned_colour_judge)
    if colour_judge is not None:
        view = PartView(labels, pts, cols, normals, edges[keep | colour_only], pixels)
        labels = join_colour_splits(labels, view, edges[colour_only], colour_judge)
    depth_judge = _pair_judge(cfg, "depth_join", depth_judge, learned_depth_judge)
    if depth_judge is not None:
        cut = edges[~keep]  # a depth step is longer than cluster_distance_m: never kept
        steps = cut[depth_step_edges(pts, cut, cfg.cluster_distance_m)]
        view = PartView(labels, pts, cols, normals, np.concatenate([edges[keep | colour_only],
                                                                    steps]), pixels)
        labels = join_depth_splits(labels, view, steps, depth_judge)
    return labels, normals, edges, keep


def _pair_judge(cfg: PerceptionConfig, key: str, given, wrap):
    """`given` when a judge is passed, else the one cfg.<key> names ("learned": the weights
    at cfg.<key>_weights, wrapped by wrap; "off": None); ConfigError for another mode."""
    mode = getattr(cfg, key)
    if mode not in ("off", "learned"):
        raise ConfigError(f"perception.{key} = {mode!r}; valid: off, learned")
    if given is None and mode == "learned":
        return wrap(load_crease_judge(getattr(cfg, f"{key}_weights")))
    return given


def _labels_of(comps: list[np.ndarray], n: int) -> np.ndarray:
    """(n,) component index of each point, -1 where none."""
    labels_of = np.full(n, -1, np.int64)
    for k, members in enumerate(comps):
        labels_of[members] = k
    return labels_of


def take_floor_objects(comps: list[np.ndarray], reasons: list, flags: list[list[str]],
                       touch: np.ndarray, pts: np.ndarray, normals: np.ndarray,
                       edges: np.ndarray, keep: np.ndarray, cfg: PerceptionConfig):
    """The objects lying on each container's floor (perception/container_floor.py) taken
    out of its cluster as objects of their own (flag "on_container_floor"); a cluster that
    touches a container wall and holds a wide floor is that floor (reason
    "container_floor"). A cluster lying flat at a container's floor level inside it is a
    piece of that floor that came apart at a shadow or a colour step (held-out bins 3, 8, 13,
    48: slabs of 600-1300 pixels, 5-16 mm high on floors 5-8 mm up, became objects).
    Returns the new comps, reasons and flags."""
    walls = [k for k, r in enumerate(reasons) if r == "container_wall"]
    out = list(zip(comps, reasons, flags))
    floors, held = [], []  # (level, clearance) of each container's floor; its points
    for k, (members, reason, _) in enumerate(zip(comps, reasons, flags)):
        floor_like = reason is None and touch[k, walls].any() and is_wide_floor(
            pts[members], normals[members])
        if reason not in ("container_wall", "container_floor") and not floor_like:
            continue
        inside = np.zeros(len(pts), bool)
        inside[members] = True
        own = inside[edges[:, 0]] & inside[edges[:, 1]]
        # the lower bar of a lone component: a part standing on the floor clear of the
        # walls is no fragment (training bins: recall 0.63 -> 0.68, no false piece more)
        floor = floor_extent(pts[members], normals[members])  # once, for both uses
        found = [] if floor is None else objects_on_floor(
            members, pts, normals, edges[own], keep[own], cfg,
            lambda p: is_object_sized(p, cfg, cfg.min_isolated_object_points),
            reason == "container_wall", floor)
        if floor is not None:
            floors.append(floor)
        held.append(members)
        rest = clear_around(np.setdiff1d(members, np.concatenate(found)), found, pts, normals) \
            if found else members
        out[k] = (rest, "container_floor" if floor_like else reason, [])
        out += [(part, None, ["on_container_floor"]) for part in found]
    # the bin's walls and floor may be several clusters: inside any is inside their hull
    outline = hull_xy(pts[np.concatenate(held)]) if floors else None
    for k in range(len(comps) if outline is not None else 0):
        if out[k][1] is None and any(is_floor_piece(pts[out[k][0]], floor, outline)
                                     for floor in floors):
            out[k] = (out[k][0], "container_floor", [])
    return [c for c, _, _ in out], [r for _, r, _ in out], [f for _, _, f in out]


def _touch_matrix(comps: list[np.ndarray], labels_of: np.ndarray, pts: np.ndarray,
                  edges: np.ndarray, gap_m: float) -> np.ndarray:
    """(C, C) bool: components joined by a grid edge shorter than gap_m in 3D."""
    n = len(comps)
    a, b = labels_of[edges[:, 0]], labels_of[edges[:, 1]]
    close = np.linalg.norm(pts[edges[:, 0]] - pts[edges[:, 1]], axis=1) < gap_m
    pick = (a >= 0) & (b >= 0) & (a != b) & close
    touch = np.zeros((n, n), bool)
    touch[a[pick], b[pick]] = True
    return touch | touch.T


def segment_scene(points_table: np.ndarray, colors: np.ndarray, pixel_indices: np.ndarray,
                  table: TablePlane, frame: RGBDFrame, cfg: PerceptionConfig,
                  edge_keep=None, crease_judge=None, colour_judge=None, depth_judge=None,
                  filled_regions=None) -> Segmentation:
    """Instance segmentation of the points above the support and their classification.

    points_table: (N, 3) float, table frame (table z = 0), metres; colors (N, 3) in [0, 1];
    pixel_indices (N,) flat indices into the (H, W) image. edge_keep, crease_judge,
    colour_judge, depth_judge: see component_labels. filled_regions: (H * W,) the regions of
    dropped depth perception/dropout.py filled, each one object (join_within_regions).
    """
    shape = frame.depth_m.shape
    selected = select_above_table(points_table, table, cfg, pixel_indices, shape)
    if len(selected) == 0:
        return Segmentation([])
    pts, cols, pixels = points_table[selected], colors[selected], pixel_indices[selected]
    labels, normals, edges, keep = component_labels(pts, cols, pixels,
                                                    table.table_from_cam[:3, 3], shape, cfg,
                                                    edge_keep, crease_judge, colour_judge,
                                                    ~(frame.depth_m.reshape(-1) > 0),
                                                    depth_judge)
    if cfg.ring_arcs:
        labels = join_ring_arcs(labels, pts)
    labels = join_within_regions(labels, pixels, filled_regions)
    on_support = np.abs(points_table[:, 2]) < cfg.plane_distance_m
    if table.support_mask is not None:
        on_support &= table.support_mask.reshape(-1)[pixel_indices]
    support_height = np.full(shape[0] * shape[1], np.nan)
    support_height[pixel_indices[on_support]] = points_table[on_support, 2]
    comps = []
    label_image = np.full(shape[0] * shape[1], -1, np.int64)
    label_image[pixels] = labels
    sizes = np.bincount(labels)
    members_of = label_members(labels, len(sizes))
    smallest = min(cfg.min_object_points, cfg.min_isolated_object_points)
    for comp in np.unique(labels):
        if sizes[comp] < smallest:  # under either voxel bar even before its skirt is trimmed
            continue
        members = members_of[comp]
        members = members[trim_skirt(pts[members])]
        if not (is_object_sized(pts[members], cfg)
                or (is_object_sized(pts[members], cfg, cfg.min_isolated_object_points)
                    and np.percentile(pts[members, 2], LOW_PERCENTILE) <= CONTACT_M
                    and stands_alone(comp, pixels[members], label_image, sizes, shape)
                    and sharp_rim(pixels[members], pts[members, 2], support_height, shape))):
            continue
        z = pts[members, 2]
        if np.percentile(z, 90) < FLAT_HEIGHT_M and not steps_up_from_support(
                pixels[members], float(z.mean()), support_height, shape):
            continue
        comps.append(members)
    labels_of = _labels_of(comps, len(pts))
    at_border = [reaches_in_from_border(pixels[c], pts[c, 2], shape, cfg.border_margin_px)
                 for c in comps]
    touch = _touch_matrix(comps, labels_of, pts, edges, STACK_GAP_M)
    reasons, flags = classify_clusters(comps, pts, touch, at_border,
                                       support_outline(points_table, on_support))
    if cfg.container_floor_objects:
        comps, reasons, flags = take_floor_objects(comps, reasons, flags, touch, pts, normals,
                                                   edges, keep, cfg)
        touch = _touch_matrix(comps, _labels_of(comps, len(pts)), pts, edges, STACK_GAP_M)
    comps = hand_band_to_stacked(comps, flags, touch, pts)
    comps, reasons, flags, touch = merge_hollow_insides(comps, reasons, flags, touch, pts,
                                                        cols)
    return _assemble(comps, reasons, flags, selected, pts, normals, touch)


def merge_hollow_insides(comps: list[np.ndarray], reasons: list, flags: list[list[str]],
                         touch: np.ndarray, pts: np.ndarray, cols: np.ndarray):
    """Join the inside of a hollow object (a bowl, a cup seen from above) to its outside.

    The rim between them is often lost (a depth edge in front, a thin band at the sides), so
    the inside is a cluster that nothing visible holds up (flag contact_hidden). It is the
    same object as a grounded cluster whose points come within INSIDE_GAP_M of it in 3D,
    whose top it reaches (tops within INSIDE_TOP_M: the shared rim), which it does not
    rest on (its lowest points are below that top) and whose colour it shares (mean
    chromaticities within INSIDE_CHROMA: a grey plate leaning on a yellow box of its height
    was joined to it in a held-out sparse scene; an inside surrounded by its outside in xy
    would not do, a bowl seen obliquely shows its inside behind its front wall).
    Returns the lists without the joined insides, and the touch matrix to match."""
    from scipy.spatial import cKDTree

    alive = [True] * len(comps)
    low = [float(np.percentile(pts[c, 2], 2)) for c in comps]
    top = [float(np.percentile(pts[c, 2], 98)) for c in comps]
    for k in range(len(comps)):
        if reasons[k] is not None or "contact_hidden" not in flags[k]:
            continue
        for j in range(len(comps)):
            if (j == k or not alive[j] or reasons[j] is not None or "contact_hidden" in flags[j]
                    or "stacked" in flags[j] or abs(top[k] - top[j]) > INSIDE_TOP_M
                    or low[k] > top[j] - STACK_GAP_M):
                continue
            gap, _ = cKDTree(pts[comps[j]]).query(pts[comps[k]], k=1,
                                                   distance_upper_bound=INSIDE_GAP_M)
            if np.isfinite(gap).sum() >= INSIDE_MIN_POINTS and _chroma_distance(
                    cols[comps[k]], cols[comps[j]]) <= INSIDE_CHROMA:
                comps[j] = np.sort(np.concatenate([comps[j], comps[k]]))
                touch[j] |= touch[k]
                touch[:, j] |= touch[:, k]
                alive[k] = False
                break
    keep = [k for k in range(len(comps)) if alive[k]]
    return ([comps[k] for k in keep], [reasons[k] for k in keep], [flags[k] for k in keep],
            touch[np.ix_(keep, keep)])


def _chroma_distance(colors_a: np.ndarray, colors_b: np.ndarray) -> float:
    """Distance of the mean chromaticities (rgb / (r + g + b)) of two point sets: shading
    (a bowl's darker inside) changes brightness, not chromaticity."""
    def chroma(colors):
        mean = colors.mean(axis=0)
        return mean / max(float(mean.sum()), 1e-6)
    return float(np.linalg.norm(chroma(colors_a) - chroma(colors_b)))


def reaches_in_from_border(pixels: np.ndarray, z: np.ndarray, shape: tuple[int, int],
                           margin_px: int) -> bool:
    """True when a cluster (flat pixel indices (n,), heights (n,)) is cut by the image border
    and rises towards it: its points within margin_px of the border lie BORDER_RISE_M higher
    than its median (an arm reaching in; an object cut by the border shows its lower part
    there, or its flat top, level within the noise)."""
    rows, cols = np.divmod(pixels, shape[1])
    edge = ((rows < margin_px) | (rows >= shape[0] - margin_px) | (cols < margin_px)
            | (cols >= shape[1] - margin_px))
    return bool(edge.any() and z[edge].mean() > np.median(z) + BORDER_RISE_M)


def _assemble(comps, reasons, flags, selected, pts, normals, touch) -> Segmentation:
    """Segmentation from classified components: objects ordered by first index; excluded
    records in component order; statics from containers and from excluded clusters that an
    object touches."""
    objects = [k for k, r in enumerate(reasons) if r is None]
    holding = [k for k, r in enumerate(reasons) if r is not None
               and r not in ("held_from_border", "held_above")
               and (r.startswith("container") or touch[k, objects].any())]
    order = sorted(objects, key=lambda k: int(selected[comps[k]][0]))
    return Segmentation(
        objects=[selected[comps[k]] for k in order], object_flags=[flags[k] for k in order],
        excluded=[excluded_record(pts[c], r, len(c)) for c, r in zip(comps, reasons)
                  if r is not None],
        statics=make_static_parts([(reasons[k], pts[comps[k]], normals[comps[k]])
                                   for k in holding]))


def segment_objects(points_table: np.ndarray, colors: np.ndarray, pixel_indices: np.ndarray,
                    table: TablePlane, frame: RGBDFrame, cfg: PerceptionConfig
                    ) -> list[np.ndarray]:
    """The objects of segment_scene: one int64 index array (ascending) into the inputs per
    object, ordered by their first index (deterministic)."""
    return segment_scene(points_table, colors, pixel_indices, table, frame, cfg).objects
