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

DEPTH_STEP_MAX_M = 0.1  # longer steps lie between things too far apart to be one object

# The candidates, the judge's guards (a container's wall or floor joins nothing; pairs whose
# chromaticities differ beyond colour_joins.CHROMA_JOIN_MAX never join) and the transitive
# joins are the colour splits' own; only the border differs (depth steps, not colour cuts).
depth_split_pairs = colour_split_pairs  # (labels, step edges) -> (P, 2) bordering pairs
learned_depth_judge = learned_colour_judge  # CreaseJudge -> callable(view, pairs) -> (P,) bool
join_depth_splits = join_colour_splits  # (labels, view, step edges, judge) -> (N,) labels


def depth_step_edges(points: np.ndarray, edges: np.ndarray, cluster_distance_m: float
                     ) -> np.ndarray:
    """(E,) bool: the grid edges (E, 2) that are depth steps between two surfaces near
    each other (3D length in (cluster_distance_m, DEPTH_STEP_MAX_M])."""
    length = np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1)
    return (length > cluster_distance_m) & (length <= DEPTH_STEP_MAX_M)
