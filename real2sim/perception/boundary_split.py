"""Splitting merged objects at learned boundaries (perception.boundary_split = "learned").

Two touching objects stay one component when every grid edge between them passes the
distance-and-colour budget (segment.py): at a blurred border each edge's colour step is small
although the two objects' colours differ. An edge judge (an MLP over EDGE_FEATURE_NAMES: the
edge's own steps and those between pixels 2 and 4 beyond its ends, trained on synthetic scenes
whose masks say which kept edges lie between two objects) scores each kept edge's boundary
probability. A cut needs every bridging edge, so the split is a seeded watershed instead:
  * seeds are the connected pixels all of whose edges score under SEED_P, in groups of at
    least MIN_SEED points;
  * the component's pixels are flooded from them over the image of each pixel's highest
    edge score (skimage's watershed), so each seed takes the pixels nearest in score;
  * regions whose shared border scores under MERGE_P on average join, and a region that is
    not object-sized joins the neighbour it shares most border with.
The pairs of regions left apart are then judged like colour splits (colour_joins.py): a
CreaseJudge trained on such pairs (`real2sim train` with `joins = "boundary"`) joins those
it finds one object. Thresholds chosen on the dev set (docs/results.md, "Session 26").
"""
from __future__ import annotations

import numpy as np

from real2sim.perception.creases import graph_components

SEED_P = 0.2  # edges under this score are inside an object
MIN_SEED = 100  # points of a seed, at least (smaller groups are texture or noise)
MERGE_P = 0.85  # neighbouring regions whose border scores under this on average join
OFFSETS_PX = (2, 4)  # the wider baselines, pixels beyond each end of the edge
EDGE_FEATURE_NAMES = (
    "length", "rgb", "chroma", "normal_cos", "concavity",
    "length_2", "rgb_2", "chroma_2", "normal_cos_2", "concavity_2", "valid_2",
    "length_4", "rgb_4", "chroma_4", "normal_cos_4", "concavity_4", "valid_4",
    "texture_max", "texture_min", "height_low", "height_high", "range", "brightness",
)


def unit_steps(edges: np.ndarray, pixels: np.ndarray, width: int) -> np.ndarray:
    """The grid edges (E, 2) between horizontal or vertical neighbours: the ones scored (a
    third of the grid's, and each pixel keeps up to four; diagonals and 2-pixel steps add
    cost, not borders)."""
    a, b = pixels[edges[:, 0]], pixels[edges[:, 1]]
    steps = np.abs(a // width - b // width) + np.abs(a % width - b % width)
    return edges[steps == 1]


def _step_features(pts, cols, hue, normals, a, b, cluster_distance_m):
    d = pts[a] - pts[b]
    length = np.linalg.norm(d, axis=1)
    concavity = np.einsum("ij,ij->i", normals[a] - normals[b], d) / np.maximum(length, 1e-6)
    return [length / cluster_distance_m, np.linalg.norm(cols[a] - cols[b], axis=1),
            np.linalg.norm(hue[a] - hue[b], axis=1),
            np.einsum("ij,ij->i", normals[a], normals[b]), concavity]


def edge_features(pts: np.ndarray, cols: np.ndarray, normals: np.ndarray, pixels: np.ndarray,
                  shape: tuple[int, int], edges: np.ndarray, cluster_distance_m: float,
                  camera: np.ndarray) -> np.ndarray:
    """(E, len(EDGE_FEATURE_NAMES)) features of grid edges (E, 2) between the points
    (N, 3; table frame) at flat pixel indices pixels (N,) of an image of this shape. A pixel
    beyond an end without a point stands in as that end (its valid_* flag 0)."""
    from real2sim.perception.segment import chroma  # segment imports this module
    h, w = shape
    index = np.full(h * w, -1, np.int64)
    index[pixels] = np.arange(len(pts))
    row, col = pixels // w, pixels % w
    i, j = edges[:, 0], edges[:, 1]
    step_r, step_c = np.sign(row[j] - row[i]), np.sign(col[j] - col[i])
    hue = chroma(cols)
    feats = _step_features(pts, cols, hue, normals, i, j, cluster_distance_m)
    beyond = {}
    for k in OFFSETS_PX:
        a = index[np.clip(row[i] - k * step_r, 0, h - 1) * w
                  + np.clip(col[i] - k * step_c, 0, w - 1)]
        b = index[np.clip(row[j] + k * step_r, 0, h - 1) * w
                  + np.clip(col[j] + k * step_c, 0, w - 1)]
        valid = (a >= 0) & (b >= 0)
        a, b = np.where(a >= 0, a, i), np.where(b >= 0, b, j)
        beyond[k] = (a, b)
        wide = _step_features(pts, cols, hue, normals, a, b, cluster_distance_m)
        feats += [wide[0] / (k + 1)] + wide[1:] + [valid.astype(np.float64)]
    a, b = beyond[OFFSETS_PX[0]]
    texture_a = np.linalg.norm(cols[a] - cols[i], axis=1)
    texture_b = np.linalg.norm(cols[b] - cols[j], axis=1)
    z = pts[:, 2]
    feats += [np.maximum(texture_a, texture_b), np.minimum(texture_a, texture_b),
              np.minimum(z[i], z[j]), np.maximum(z[i], z[j]),
              np.linalg.norm(pts[i] - camera, axis=1), 0.5 * (cols[i].mean(1) + cols[j].mean(1))]
    return np.stack(feats, 1)


def _regions(members: np.ndarray, kept: np.ndarray, score: np.ndarray, pixels: np.ndarray,
             shape: tuple[int, int]) -> np.ndarray:
    """(len(members),) watershed region of each member point (0..R-1; R = 1: no split);
    kept (M, 2): the kept edges inside the component, in member indices, score (M,)."""
    from skimage.segmentation import watershed
    n = len(members)
    strongest = np.zeros(n)
    np.maximum.at(strongest, kept[:, 0], score)
    np.maximum.at(strongest, kept[:, 1], score)
    calm = strongest < SEED_P
    seeds = np.where(calm, graph_components(kept[calm[kept[:, 0]] & calm[kept[:, 1]]], n), -1)
    ids, counts = np.unique(seeds[seeds >= 0], return_counts=True)
    big = ids[counts >= MIN_SEED]
    if len(big) < 2:
        return np.zeros(n, np.int64)
    marker_of = np.zeros(int(seeds.max()) + 2, np.int64)
    marker_of[big] = np.arange(1, len(big) + 1)
    row, col = pixels[members] // shape[1], pixels[members] % shape[1]
    row, col = row - row.min(), col - col.min()  # the component's bounding box only
    crop = (int(row.max()) + 1, int(col.max()) + 1)
    image, markers = np.ones(crop), np.zeros(crop, np.int64)
    mask = np.zeros(crop, bool)
    image[row, col], mask[row, col] = strongest, True
    markers[row, col] = np.where(seeds >= 0, marker_of[np.maximum(seeds, 0)], 0)
    flooded = watershed(image, markers, connectivity=2, mask=mask)[row, col]
    # a member the flood cannot reach (cut off in the image) keeps the first region
    return np.maximum(flooded - 1, 0)


def _join_weak_borders(region: np.ndarray, kept: np.ndarray, score: np.ndarray) -> np.ndarray:
    """Regions whose shared border scores under MERGE_P on average joined; (n,) 0..R'-1."""
    a, b = region[kept[:, 0]], region[kept[:, 1]]
    cross = a != b
    k = int(region.max()) + 1
    total, count = np.zeros((k, k)), np.zeros((k, k))
    np.add.at(total, (a[cross], b[cross]), score[cross])
    np.add.at(count, (a[cross], b[cross]), 1.0)
    total, count = total + total.T, count + count.T
    weak = np.argwhere((count > 0) & (total < MERGE_P * count))
    return graph_components(weak, k)[region]


def _absorb_small(region: np.ndarray, kept: np.ndarray, sized) -> np.ndarray:
    """Regions for which sized(member indices) is False joined to the neighbour they share
    most border with, smallest first (one without a kept edge to another stays); (n,)
    0..R'-1."""
    alone: set[int] = set()
    while region.max() > 0:
        ids, counts = np.unique(region, return_counts=True)
        small = [r for r in ids[np.argsort(counts, kind="stable")]
                 if int(r) not in alone and not sized(np.flatnonzero(region == r))]
        if not small:
            break
        r = small[0]
        a, b = region[kept[:, 0]], region[kept[:, 1]]
        border = np.concatenate([b[(a == r) & (b != r)], a[(b == r) & (a != r)]])
        if len(border) == 0:
            alone.add(int(r))
            continue
        region = np.where(region == r, np.bincount(border).argmax(), region)
        old = np.unique(region)
        alone = {int(np.searchsorted(old, q)) for q in alone if q in old}
        region = np.searchsorted(old, region)
    return region


def split_at_boundaries(labels: np.ndarray, kept: np.ndarray, score: np.ndarray,
                        pixels: np.ndarray, shape: tuple[int, int], sized
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(labels (N,) with components split at their boundaries, the kept edges (B, 2) on the
    new borders). kept (E, 2): the kept grid edges, score (E,): their boundary
    probabilities (segment scores unit_steps only); sized(point indices) -> bool:
    object-sized (segment.is_object_sized)."""
    labels = labels.copy()
    inside = labels[kept[:, 0]] == labels[kept[:, 1]]
    suspect = np.unique(labels[kept[inside & (score >= SEED_P), 0]])
    sizes = np.bincount(labels)
    next_label = int(labels.max()) + 1
    for comp in suspect[sizes[suspect] >= 2 * MIN_SEED]:
        members = np.flatnonzero(labels == comp)
        local = np.full(len(labels), -1, np.int64)
        local[members] = np.arange(len(members))
        mine = inside & (labels[kept[:, 0]] == comp)
        edges, edge_score = local[kept[mine]], score[mine]
        region = _regions(members, edges, edge_score, pixels, shape)
        if region.max() == 0:
            continue
        region = _join_weak_borders(region, edges, edge_score)
        region = _absorb_small(region, edges, lambda idx: sized(members[idx]))
        for r in range(1, int(region.max()) + 1):
            labels[members[region == r]] = next_label
            next_label += 1
    border = inside & (labels[kept[:, 0]] != labels[kept[:, 1]])
    return labels, kept[border]


def learned_edge_scores(judge):
    """callable(pts, cols, normals, pixels, shape, kept (E, 2), cluster_distance_m, camera)
    -> (E,) boundary probabilities of a CreaseJudge trained on EDGE_FEATURE_NAMES."""
    def score(pts, cols, normals, pixels, shape, kept, cluster_distance_m, camera):
        return judge.probabilities(edge_features(pts, cols, normals, pixels, shape, kept,
                                                 cluster_distance_m, camera))
    return score
