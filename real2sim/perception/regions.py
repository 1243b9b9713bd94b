"""Touching objects joined by a few grid edges come apart: regions are formed on a stricter
edge test (colour weighs STRICT_COLOUR_FACTOR times more) and neighbouring regions join when
most of the grid edges between them pass the ordinary test (join_regions); a component of
the ordinary test that holds two object-sized such groups is split between them
(split_leaks).

Why: connected components join two objects through any single kept edge. On the 100
issue-10 held-out scenes, of the grid edges between two touching objects that the
segmentation merged, a median 18 % passed the edge test (those between objects it kept
apart: 3 %), while inside an object nearly all do: a share along the shared boundary tells
a leak from one surface where a count of one cannot. The stricter test cuts textured
surfaces into more regions, and the share joins them back: their boundaries pass the
ordinary test. Used when perception.split_leaks is set (off by default: it also splits bin
floors and walls into pieces that pass as objects, docs/results.md "Session 7").
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from real2sim.perception.creases import graph_components

STRICT_COLOUR_FACTOR = 2.0  # colour weight of the region test, times the ordinary one
REGION_KEEP_SHARE = 0.5  # regions join when this share of the edges between them is kept
REGION_MIN_EDGES = 3  # and at least this many of them are
# Smaller regions (slivers along a boundary, specks) join afterwards the neighbour they share
# the most kept edges with, so they never bridge two large ones.
REGION_MIN_POINTS = 40


def _pair_counts(a: np.ndarray, b: np.ndarray, n: int, weight: np.ndarray):
    """Unique (lo, hi) region pairs of the edges with a != b, their edge counts and the
    counts of the edges with weight True."""
    pick = a != b
    lo, hi = np.minimum(a[pick], b[pick]), np.maximum(a[pick], b[pick])
    key = lo.astype(np.int64) * n + hi
    keys, inverse = np.unique(key, return_inverse=True)
    total = np.bincount(inverse, minlength=len(keys))
    kept = np.bincount(inverse, weights=weight[pick].astype(float), minlength=len(keys))
    return np.stack([keys // n, keys % n], 1), total, kept


def join_regions(regions: np.ndarray, edges: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """(N,) labels 0..L-1: regions (N,) (components of the strict test) joined where the
    share of kept edges (E,) bool among the grid edges (E, 2) between two regions of
    REGION_MIN_POINTS or more reaches REGION_KEEP_SHARE; smaller regions then join the
    neighbour they share the most kept edges with."""
    _, regions = np.unique(regions, return_inverse=True)
    n = int(regions.max()) + 1 if len(regions) else 0
    if n < 2:
        return regions
    sizes = np.bincount(regions, minlength=n)
    a, b = regions[edges[:, 0]], regions[edges[:, 1]]
    pairs, total, kept_count = _pair_counts(a, b, n, kept)
    large = (sizes[pairs[:, 0]] >= REGION_MIN_POINTS) & (sizes[pairs[:, 1]] >= REGION_MIN_POINTS)
    join = large & (kept_count >= REGION_MIN_EDGES) & (kept_count >= REGION_KEEP_SHARE * total)
    group = graph_components(pairs[join], n)  # no pair: every region its own group
    small = sizes < REGION_MIN_POINTS
    for _ in range(4):  # slivers next to slivers reach a large region in a few passes
        ga, gb = group[pairs[:, 0]], group[pairs[:, 1]]
        moves = {}
        for (ra, rb), g_a, g_b, count in zip(pairs, ga, gb, kept_count):
            if count == 0 or g_a == g_b:
                continue
            for src, dst in ((ra, g_b), (rb, g_a)):
                if small[src] and (src not in moves or count > moves[src][1]):
                    moves[src] = (dst, count)
        if not moves:
            break
        for src, (dst, _) in sorted(moves.items()):
            group[src] = dst
        small[list(moves)] = False
        _, group = np.unique(group, return_inverse=True)
    return group[regions]


def split_leaks(components: np.ndarray, groups: np.ndarray, edges: np.ndarray,
                kept: np.ndarray, is_object: Callable[[np.ndarray], bool]) -> np.ndarray:
    """(N,) labels: each component (N,) of the ordinary edge test that holds two or more
    object-sized groups (N,) of join_regions is split between them; its smaller groups join
    the object-sized group they share the most kept edges (E,) with (the largest when none).
    A component with at most one object-sized group stays whole, so the stricter test never
    cuts a surface into pieces that only an object-sized leak would justify."""
    labels = components.copy()
    next_label = int(components.max()) + 1 if len(components) else 0
    a, b = edges[:, 0], edges[:, 1]
    inside = (components[a] == components[b]) & kept & (groups[a] != groups[b])
    for comp in np.unique(components):
        members = np.flatnonzero(components == comp)
        present, sizes = np.unique(groups[members], return_counts=True)
        if len(present) < 2:
            continue
        big = [g for g in present if is_object(members[groups[members] == g])]
        if len(big) < 2:
            continue
        largest = max(big, key=lambda g: int(sizes[present == g][0]))
        target = {g: g for g in big}
        pick = inside & (components[a] == comp)
        ga, gb = groups[a[pick]], groups[b[pick]]
        for g in present:
            if g in target:
                continue
            others = np.concatenate([gb[ga == g], ga[gb == g]])
            others = others[np.isin(others, big)]
            target[g] = (np.bincount(others).argmax() if len(others) else largest)
        for k, g in enumerate(sorted(big)):
            if k == 0:
                continue  # the first keeps the component's label
            owned = [h for h, t in target.items() if t == g]
            labels[members[np.isin(groups[members], owned)]] = next_label
            next_label += 1
    return labels
