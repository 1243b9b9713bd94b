"""Depth-split joins (perception/depth_joins.py): which grid edges are depth steps, which
components are candidates, how the judge's answers are applied, and that the segmentation
asks the judge."""
from __future__ import annotations

import numpy as np
from perception_scenes import Box, Scene, render_scene

from real2sim.config import PerceptionConfig
from real2sim.perception.depth_joins import (DEPTH_STEP_MAX_M, depth_split_pairs,
                                             depth_step_edges, join_depth_splits,
                                             learned_depth_judge)
from real2sim.perception.geometric import perceive_geometric
from real2sim.perception.part_pairs import PartView


def test_a_depth_step_is_longer_than_the_cluster_distance_and_not_far():
    points = np.array([[0, 0, 0], [0, 0, 0.005], [0, 0, 0.03], [0, 0, DEPTH_STEP_MAX_M + 0.01]],
                      float)
    edges = np.array([[0, 1], [0, 2], [0, 3]])
    assert depth_step_edges(points, edges, 0.012).tolist() == [False, True, False]


def _two_parts(rows=20, cols=(10, 10)):
    """(labels, grid edges, step flags) of a grid cut into two parts along one column seam."""
    labels_row = np.repeat(np.arange(len(cols)), cols)
    r, c = np.mgrid[0:rows, 0:len(labels_row)]
    labels = labels_row[c].reshape(-1)
    index = r * c.shape[1] + c
    edges = np.concatenate([np.stack([index[:, :-1].ravel(), index[:, 1:].ravel()], 1),
                            np.stack([index[:-1].ravel(), index[1:].ravel()], 1)])
    return labels, edges, labels[edges[:, 0]] != labels[edges[:, 1]]


def test_candidates_border_along_depth_steps_and_are_not_specks():
    labels, edges, seam = _two_parts()
    assert depth_split_pairs(labels, edges[seam]).tolist() == [[0, 1]]
    assert len(depth_split_pairs(labels, edges[seam][:3])) == 0  # 3 links: no border
    labels, edges, seam = _two_parts(cols=(10, 1))  # a 20-point speck
    assert len(depth_split_pairs(labels, edges[seam])) == 0


def test_the_judge_decides():
    labels, edges, seam = _two_parts()
    view = PartView(labels, np.zeros((len(labels), 3)), np.zeros((len(labels), 3)),
                    np.zeros((len(labels), 3)), edges, np.arange(len(labels)))
    joined = join_depth_splits(labels, view, edges[seam],
                               lambda v, pairs: np.ones(len(pairs), bool))
    kept = join_depth_splits(labels, view, edges[seam],
                             lambda v, pairs: np.zeros(len(pairs), bool))
    assert len(np.unique(joined)) == 1 and np.array_equal(kept, labels)


class _AlwaysOne:
    threshold = 0.5

    def probabilities(self, features):
        return np.ones(len(features))


def test_red_against_blue_never_joins_whatever_the_judge_says():
    rng = np.random.default_rng(1)
    points = np.concatenate([rng.uniform([x, -0.025, 0.0], [x + 0.05, 0.025, 0.05], (300, 3))
                             for x in (-0.05, 0.0)])
    parts = np.repeat([0, 1], 300)
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))

    def allowed(second_rgb):
        colours = np.repeat([[0.8, 0.1, 0.1], second_rgb], 300, axis=0)
        view = PartView(parts, points, colours, normals, np.zeros((0, 2), np.int64),
                        np.arange(len(points)))
        return bool(learned_depth_judge(_AlwaysOne())(view, np.array([[0, 1]]))[0])

    assert allowed([0.5, 0.06, 0.06]) and not allowed([0.1, 0.2, 0.85])


def test_segmentation_asks_the_depth_judge_about_a_box_seen_behind_a_box():
    # one colour, 3 cm apart in depth: the far box's top rises over the near one in the image,
    # so the two border along a depth step only (as a handle's lever over its rosette)
    grey = (0.5, 0.5, 0.55)
    scene = Scene(shapes=[Box((0.0, -0.05), (0.08, 0.05, 0.08), 0.0, grey),
                          Box((0.0, 0.03), (0.08, 0.05, 0.14), 0.0, grey)])
    frame, _, _ = render_scene(scene)
    cfg = PerceptionConfig()
    assert cfg.depth_join == "off"
    today = perceive_geometric(frame, cfg, complete=False)
    apart = perceive_geometric(frame, cfg, complete=False,
                               depth_judge=lambda v, pairs: np.zeros(len(pairs), bool))
    asked = []

    def yes(view, pairs):
        asked.append(len(pairs))
        return np.ones(len(pairs), bool)

    joined = perceive_geometric(frame, cfg, complete=False, depth_judge=yes)
    assert len(today.objects) == len(apart.objects) == 2
    assert asked and len(joined.objects) == 1
