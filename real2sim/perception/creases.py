"""Concave-boundary splitting (LCCP-like) of the segmentation graph and the rules that
undo splits that do not separate two objects.

Crease criterion (crease_points): two points 3-4 pixels apart (CREASE_OFFSETS), closer than
CREASE_REACH x cluster_distance_m in 3D, whose normals, averaged over a CREASE_SMOOTH_PX
window, differ by more than CREASE_DEG and close up towards each other
((n_i - n_j) . (p_i - p_j) < 0, LCCP's concavity test) mark a concave crease: where a box
stands on a box, an object meets a bin's floor or wall, or a cup's inner wall meets its
bottom. Crease points are taken out of the graph, the parts are labelled, and the crease
points join their most similar neighbouring part (attach_crease_points). Then
merge_grounded_parts joins the parts that are one object, and hand_band_to_stacked gives the
crease band to the object on top.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError

from real2sim.config import PerceptionConfig
from real2sim.perception.support import (CONTACT_M, LOW_PERCENTILE, STACK_GAP_M, container_kind,
                                         is_container_floor)

GRID_OFFSETS = ((0, 1), (1, 0), (1, 1), (1, -1), (0, 2), (2, 0), (2, 2), (2, -2))
CREASE_OFFSETS = ((0, 4), (4, 0), (3, 3), (3, -3))  # pairs that straddle a crease
CREASE_REACH = 2.5  # crease pairs are at most this many cluster_distance_m apart
CREASE_SMOOTH_PX = 5  # normals are averaged over this image window for the crease test
CREASE_DEG = 35.0  # smoothed normals of a crease pair differ by more than this


def build_grid_edges(pixel_indices: np.ndarray, shape: tuple[int, int],
                     offsets: tuple[tuple[int, int], ...] = GRID_OFFSETS) -> np.ndarray:
    """(E, 2) int64 pairs of positions into pixel_indices that are image-grid neighbours
    (pixel (r, c) and (r + dr, c + dc) for each (dr, dc) of offsets)."""
    h, w = shape
    position = np.full(h * w, -1, np.int64)
    position[pixel_indices] = np.arange(len(pixel_indices))
    position = position.reshape(h, w)
    edges = []
    for dr, dc in offsets:  # pixel (r, c) links to (r + dr, c + dc)
        c0, c1 = max(0, -dc), w - max(0, dc)
        a = position[0:h - dr, c0:c1]
        b = position[dr:h, c0 + dc:c1 + dc]
        both = (a >= 0) & (b >= 0)
        edges.append(np.stack([a[both], b[both]], axis=1))
    return np.concatenate(edges, axis=0) if edges else np.zeros((0, 2), np.int64)


def smooth_normals(normals: np.ndarray, pixels: np.ndarray, shape: tuple[int, int]
                   ) -> np.ndarray:
    """(N, 3) unit normals averaged over a CREASE_SMOOTH_PX image window (depth noise makes
    single normals scatter by tens of degrees on far surfaces)."""
    image = np.zeros((3, shape[0] * shape[1]))
    image[:, pixels] = normals.T
    out = np.stack([ndimage.uniform_filter(ch.reshape(shape), CREASE_SMOOTH_PX,
                                           mode="constant").reshape(-1)[pixels] for ch in image], 1)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-9)


def crease_points(points: np.ndarray, normals: np.ndarray, pixels: np.ndarray,
                  shape: tuple[int, int], cfg: PerceptionConfig) -> np.ndarray:
    """(N,) bool: points on a concave crease (LCCP's criterion on a wider baseline): the two
    ends of a CREASE_OFFSETS pixel pair closer than CREASE_REACH x cluster_distance_m whose
    smoothed normals (smooth_normals) differ by more than CREASE_DEG and close up towards each other
    ((n_i - n_j) . (p_i - p_j) < 0). Neighbour normals blur a crease over a few pixels, so
    adjacent pairs alone never see its full angle."""
    normals = smooth_normals(normals, pixels, shape)
    pairs = build_grid_edges(pixels, shape, CREASE_OFFSETS)
    i, j = pairs[:, 0], pairs[:, 1]
    delta = points[i] - points[j]
    near = np.linalg.norm(delta, axis=1) < CREASE_REACH * cfg.cluster_distance_m
    cos_angle = np.einsum("ij,ij->i", normals[i], normals[j])
    concave = np.einsum("ij,ij->i", normals[i] - normals[j], delta) < 0
    hit = near & concave & (cos_angle < np.cos(np.deg2rad(CREASE_DEG)))
    crease = np.zeros(len(points), bool)
    crease[i[hit]] = True
    crease[j[hit]] = True
    return crease


def attach_crease_points(labels: np.ndarray, crease: np.ndarray, normals: np.ndarray,
                         edges: np.ndarray) -> np.ndarray:
    """Give each crease point the label of its grid neighbour off the crease with the most
    similar normal (repeated so crease bands a few pixels wide fill in); (N,) labels."""
    labels = labels.copy()
    pending = crease.copy()
    both = np.concatenate([edges, edges[:, ::-1]])
    for _ in range(6):
        a, b = both[:, 0], both[:, 1]
        pick = pending[a] & ~pending[b]
        if not pick.any():
            break
        a, b = a[pick], b[pick]
        score = np.einsum("ij,ij->i", normals[a], normals[b])
        order = np.lexsort((-score, a))  # per crease point, its best neighbour first
        a, b = a[order], b[order]
        first = np.r_[True, a[1:] != a[:-1]]
        labels[a[first]] = labels[b[first]]
        pending[a[first]] = False
    return labels


def label_members(labels: np.ndarray, n_labels: int) -> list[np.ndarray]:
    """The point indices (ascending) of each label 0..n_labels-1 of (N,) labels, from one
    stable sort instead of a mask over all points per label."""
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(n_labels + 1))
    return [order[bounds[k]:bounds[k + 1]] for k in range(n_labels)]


def graph_components(edges: np.ndarray, n: int) -> np.ndarray:
    """(n,) connected-component labels of the graph with these (E, 2) edges."""
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def crease_candidates(parts: np.ndarray, points: np.ndarray, edges: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(parts (N,) relabelled 0..L-1, the unique part pairs (P, 2) sharing a kept grid edge
    (E, 2), neither a container's floor or walls, and (P,) whether the crease rule joins
    them): both stand on the support (lowest points, support.LOW_PERCENTILE, within
    support.CONTACT_M: a cup's inside and outside, an L-shape's arms), or one does not rest
    on top of the other (its lowest points are more than STACK_GAP_M below the other's top,
    the 95th percentile: a cup's inner wall seen over its rim). A box on a box stays apart,
    and a container's floor and walls (support.is_container_floor, support.container_kind)
    never join, so objects in a bin do not join its walls."""
    _, parts = np.unique(parts, return_inverse=True)
    n_parts = int(parts.max()) + 1 if len(parts) else 0
    low, top, fixed = np.zeros(n_parts), np.zeros(n_parts), np.zeros(n_parts, bool)
    for part in range(n_parts):
        pts = points[parts == part]
        low[part], top[part] = np.percentile(pts[:, 2], [LOW_PERCENTILE, 95])
        fixed[part] = is_container_floor(pts) or container_kind(pts, low[part]) is not None
    a, b = parts[edges[:, 0]], parts[edges[:, 1]]
    pick = (a != b) & ~fixed[a] & ~fixed[b]
    pairs = np.unique(np.sort(np.stack([a[pick], b[pick]], axis=1), axis=1), axis=0)
    a, b = pairs[:, 0], pairs[:, 1]
    grounded = (low[a] <= CONTACT_M) & (low[b] <= CONTACT_M)
    on_top = (low[a] >= top[b] - STACK_GAP_M) | (low[b] >= top[a] - STACK_GAP_M)
    return parts, pairs, grounded | ~on_top


def absorb_slivers(parts: np.ndarray, edges: np.ndarray, min_points: int) -> np.ndarray:
    """(N,) labels 0..L-1: each part under min_points points takes the label of the part it
    shares the most grid edges (E, 2) with, the larger on a tie (repeated, so slivers next
    to slivers reach a larger part); a part with no neighbour stays. Slivers along a crease
    band would otherwise bridge two parts that a judge keeps apart (joins are transitive)."""
    _, parts = np.unique(parts, return_inverse=True)
    for _ in range(4):
        sizes = np.bincount(parts)
        a, b = parts[edges[:, 0]], parts[edges[:, 1]]
        pick = a != b
        src = np.r_[a[pick], b[pick]]
        dst = np.r_[b[pick], a[pick]]
        small = sizes[src] < min_points
        if not small.any():
            break
        key = src[small].astype(np.int64) * len(sizes) + dst[small]
        keys, counts = np.unique(key, return_counts=True)
        order = np.lexsort((-sizes[keys % len(sizes)], -counts, keys // len(sizes)))
        keys = keys[order]
        first = np.r_[True, keys[1:] // len(sizes) != keys[:-1] // len(sizes)]
        links = np.stack([keys[first] // len(sizes), keys[first] % len(sizes)], axis=1)
        # one link out of each sliver: a group holds at most one part of min_points or more
        parts = graph_components(links, len(sizes))[parts]
    return parts


def merge_grounded_parts(parts: np.ndarray, points: np.ndarray, edges: np.ndarray,
                         judge=None, min_judged_points: int = 30) -> np.ndarray:
    """Undo the crease splits that do not separate two objects: the pairs the crease rule
    joins (crease_candidates), less those judge(parts, pairs (P, 2)) -> (P,) bool refuses
    (perception/crease_judge.py; None: the rule alone). A judge sees the parts after the
    slivers (under min_judged_points) joined their main neighbour (absorb_slivers).
    Returns (N,) labels 0..L-1."""
    if judge is not None:
        parts = absorb_slivers(parts, edges, min_judged_points)
    parts, pairs, join = crease_candidates(parts, points, edges)
    if judge is not None and join.any():
        join[join] = judge(parts, pairs[join])
    n_parts = int(parts.max()) + 1 if len(parts) else 0
    return graph_components(pairs[join], n_parts)[parts]


def hand_band_to_stacked(comps: list[np.ndarray], flags: list[list[str]], touch: np.ndarray,
                         pts: np.ndarray) -> list[np.ndarray]:
    """Points of a cluster that a "stacked" cluster rests on, lying above the stacked one's
    lowest points and inside its footprint (+ STACK_GAP_M), move to the stacked one: the
    crease band between them goes to the upper object, so the lower one's top stays flat."""
    comps = [c.copy() for c in comps]
    for k, flag in enumerate(flags):
        if "stacked" not in flag or len(comps[k]) < 3:
            continue
        base = np.percentile(pts[comps[k], 2], LOW_PERCENTILE)
        try:
            hull = ConvexHull(pts[comps[k], :2])
        except QhullError:
            continue
        for j in np.flatnonzero(touch[k]):
            other = comps[j]
            inside = np.all(pts[other, :2] @ hull.equations[:, :2].T + hull.equations[:, 2]
                            <= STACK_GAP_M, axis=1) & (pts[other, 2] > base)
            if inside.any() and (~inside).sum() >= 3:
                comps[k] = np.sort(np.concatenate([comps[k], other[inside]]))
                comps[j] = other[~inside]
    return comps
