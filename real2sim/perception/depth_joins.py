"""Joining depth splits: two object-sized components that border each other in the image
along depth steps (grid edges longer than cluster_distance_m in 3D, shorter than
DEPTH_STEP_MAX_M) are one object that hides part of itself (a door handle's lever in front
of its rosette, a drill's grip in front of its body, a camera on its stand), or one object
in front of another, which is far more common.

The distance cut cannot tell them apart and the crease and colour joins never see such a
pair; the crease judge's pair features (perception/part_pairs.py) and its MLP
(perception/crease_judge.py), trained on these pairs of synthetic scenes with their masks
(`real2sim train` with `task = "crease_join"` and `joins = "depth"`), decide, as for the
colour joins (perception/colour_joins.py, whose container and chroma guards apply here too).
"""
from __future__ import annotations

import numpy as np

from real2sim.perception.colour_joins import (colour_split_pairs, join_colour_splits,
                                              learned_colour_judge)
from real2sim.perception.part_pairs import FEATURE_NAMES

_RESTS_SMALL = FEATURE_NAMES.index("small_rests_on_large")
_RESTS_LARGE = FEATURE_NAMES.index("large_rests_on_small")
_INSIDE_SMALL = FEATURE_NAMES.index("small_inside_large")
_INSIDE_LARGE = FEATURE_NAMES.index("large_inside_small")

DEPTH_STEP_MAX_M = 0.1  # longer steps lie between things too far apart to be one object

# The candidates, the judge's guards (a container's wall or floor joins nothing; pairs whose
# chromaticities differ beyond colour_joins.CHROMA_JOIN_MAX never join) and the transitive
# joins are the colour splits' own; the border differs (depth steps, not colour cuts), and
# two dark parts (DARK_RGB) or a part stacked on the other (stacked) never join.
depth_split_pairs = colour_split_pairs  # (labels, step edges) -> (P, 2) bordering pairs
join_depth_splits = join_colour_splits  # (labels, view, step edges, judge) -> (N,) labels
# Both parts darker than this (mean RGB in [0, 1]) never join: their chromaticity carries no
# colour, so the judge cannot tell a black object seen behind another black one from one
# object hiding part of itself (dev set, perception only: 0.25 kept one wrong join fewer
# than 0.15; docs/results.md, "Session 25")
DARK_RGB = 0.25


STACKED_INSIDE = 0.5  # share of a part's footprint inside the other's that makes it stacked


def stacked(features: np.ndarray) -> np.ndarray:
    """(P,) bool: one part of each pair rests on top of the other (the crease rule's test,
    part_pairs "rests_on") with at least STACKED_INSIDE of its footprint inside the other's:
    a box on a box of its own colour borders its support along a depth step, and the judge
    has seen few such stacks."""
    return ((features[:, _RESTS_SMALL] > 0.5) & (features[:, _INSIDE_SMALL] >= STACKED_INSIDE)) \
        | ((features[:, _RESTS_LARGE] > 0.5) & (features[:, _INSIDE_LARGE] >= STACKED_INSIDE))


def learned_depth_judge(judge):
    """The joins a CreaseJudge (weights trained on depth-split pairs) allows:
    callable(PartView, pairs (P, 2)) -> (P,) bool; the colour joins' guards
    (colour_joins.learned_colour_judge), no join of two dark parts and none of a stack."""
    def refuse(pairs: np.ndarray, features: np.ndarray, stats: dict) -> np.ndarray:
        bright = {k: float(s.rgb.mean()) for k, s in stats.items()}  # mean RGB of each part
        dark = np.array([max(bright[int(p)], bright[int(q)]) < DARK_RGB for p, q in pairs],
                        bool)
        return dark | stacked(features)
    return learned_colour_judge(judge, refuse)


def depth_step_edges(points: np.ndarray, edges: np.ndarray, cluster_distance_m: float
                     ) -> np.ndarray:
    """(E,) bool: the grid edges (E, 2) that are depth steps between two surfaces near
    each other (3D length in (cluster_distance_m, DEPTH_STEP_MAX_M])."""
    length = np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1)
    return (length > cluster_distance_m) & (length <= DEPTH_STEP_MAX_M)
