"""Joining colour splits: two object-sized components of the segmentation graph that border
each other along colour-only cuts (no depth step, no crease between them) are one printed
or shaded object, or two objects of different colours that touch flush.

The edge test cannot tell (a pure colour step cuts at RGB distance 0.83 whatever lies
behind it: docs/results.md, session 8); the crease judge's pair features
(perception/part_pairs.py) and its small MLP (perception/crease_judge.py), trained on these
pairs of synthetic scenes with their masks (`real2sim train` with `task = "crease_join"` and
`joins = "colour"`), decide. A pair joins when the judge finds it one object; joins are
transitive (the connected components of the allowed pairs). A part that is a container's wall or wide floor
(support.container_kind, container_floor.is_wide_floor) joins nothing: the container's own
steps take what lies in it (with the join, the objects in a held-out bin became part of its
excluded cluster).
"""
from __future__ import annotations

import numpy as np

from real2sim.perception.container_floor import is_wide_floor
from real2sim.perception.creases import graph_components
from real2sim.perception.part_pairs import FEATURE_NAMES, PartView, pair_features, part_stats
from real2sim.perception.support import LOW_PERCENTILE, container_kind

COLOUR_LINKS = 5  # colour-only grid edges that make two components border each other
MIN_PART_POINTS = 30  # smaller pieces are joined by size (segment.merge_tiny_components)
# Pairs whose mean chromaticities differ more never join: no one-object pair of the judge's
# 665 training pairs goes beyond 0.78 (99th percentile 0.76), and past the data the MLP
# extrapolates (it joined a flat red box and a flat blue one touching, at 0.97).
CHROMA_JOIN_MAX = 0.8
_CHROMA = FEATURE_NAMES.index("chroma_distance")


def colour_split_pairs(labels: np.ndarray, colour_edges: np.ndarray) -> np.ndarray:
    """(P, 2) label pairs, smaller label first, of the components that border each other
    along COLOUR_LINKS or more of colour_edges (E, 2), each of MIN_PART_POINTS or more."""
    a, b = labels[colour_edges[:, 0]], labels[colour_edges[:, 1]]
    cross = a != b
    if not cross.any():
        return np.zeros((0, 2), np.int64)
    pairs, counts = np.unique(np.sort(np.stack([a[cross], b[cross]], 1), axis=1), axis=0,
                              return_counts=True)
    sizes = np.bincount(labels, minlength=int(labels.max()) + 1)
    return pairs[(counts >= COLOUR_LINKS) & (sizes[pairs] >= MIN_PART_POINTS).all(axis=1)]


def learned_colour_judge(judge, refuse=None):
    """The joins a CreaseJudge (weights trained on colour-split pairs) allows:
    callable(PartView, pairs (P, 2)) -> (P,) bool. refuse: optional further guard,
    callable(pairs (Q, 2), their features (Q, F), the parts' summaries (part_pairs.part_stats))
    -> (Q,) bool of the pairs never to join (perception/depth_joins.py)."""
    def allowed(view: PartView, pairs: np.ndarray) -> np.ndarray:
        container = {int(k): is_container_part(view, int(k)) for k in np.unique(pairs)}
        free = np.array([not (container[int(p)] or container[int(q)]) for p, q in pairs],
                        bool)
        join = np.zeros(len(pairs), bool)
        if free.any():
            stats = part_stats(view, pairs[free])
            features = pair_features(view, pairs[free], stats)
            join[free] = (judge.probabilities(features) >= judge.threshold) \
                & (features[:, _CHROMA] <= CHROMA_JOIN_MAX)
            if refuse is not None:
                join[free] &= ~refuse(pairs[free], features, stats)
        return join
    return allowed


def is_container_part(view: PartView, part: int) -> bool:
    """The part is a container's wall or ring, or holds a bin-wide floor level."""
    members = view.parts == part
    points = view.points[members]
    low = float(np.percentile(points[:, 2], LOW_PERCENTILE))
    return container_kind(points, low) is not None or is_wide_floor(points,
                                                                     view.normals[members])


def join_colour_splits(labels: np.ndarray, view: PartView, colour_edges: np.ndarray,
                       judge) -> np.ndarray:
    """(N,) labels with the colour-split pairs that judge(view, pairs) allows joined.
    view.parts must be labels; its edges should hold the colour-only ones, so that the
    pair features see the shared boundary."""
    pairs = colour_split_pairs(labels, colour_edges)
    if len(pairs) == 0:
        return labels
    join = np.asarray(judge(view, pairs), bool)
    return graph_components(pairs[join], int(labels.max()) + 1)[labels]
