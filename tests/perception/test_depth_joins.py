"""Depth-split joins (perception/depth_joins.py): which grid edges are depth steps, which
components are candidates, how the judge's answers are applied, and that the segmentation
asks the judge."""
from __future__ import annotations

import numpy as np
from perception_scenes import (AlwaysOneJudge, Box, Scene, render_scene, side_by_side_view,
                               strip_grid)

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


def test_candidates_border_along_depth_steps_and_are_not_specks():
    labels, edges, seam = strip_grid([10, 10])
    assert depth_split_pairs(labels, edges[seam]).tolist() == [[0, 1]]
    assert len(depth_split_pairs(labels, edges[seam][:3])) == 0  # 3 links: no border
    labels, edges, seam = strip_grid([10, 1])  # a 20-point speck
    assert len(depth_split_pairs(labels, edges[seam])) == 0


def test_the_judge_decides():
    labels, edges, seam = strip_grid([10, 10])
    view = PartView(labels, np.zeros((len(labels), 3)), np.zeros((len(labels), 3)),
                    np.zeros((len(labels), 3)), edges, np.arange(len(labels)))
    joined = join_depth_splits(labels, view, edges[seam],
                               lambda v, pairs: np.ones(len(pairs), bool))
    kept = join_depth_splits(labels, view, edges[seam],
                             lambda v, pairs: np.zeros(len(pairs), bool))
    assert len(np.unique(joined)) == 1 and np.array_equal(kept, labels)


def _joins_side_by_side(rgb_a, rgb_b) -> bool:
    """Whether the depth judge's guards let two blocks side by side, of these colours, join
    when the MLP itself would join anything."""
    view = side_by_side_view(rgb_a, rgb_b)
    return bool(learned_depth_judge(AlwaysOneJudge())(view, np.array([[0, 1]]))[0])


def test_red_against_blue_never_joins_whatever_the_judge_says():
    red = [0.8, 0.1, 0.1]
    assert _joins_side_by_side(red, [0.5, 0.06, 0.06])  # the same red in shadow
    assert not _joins_side_by_side(red, [0.1, 0.2, 0.85])


def test_two_dark_parts_never_join_whatever_the_judge_says():
    assert _joins_side_by_side([0.5, 0.5, 0.55], [0.5, 0.5, 0.55])
    assert not _joins_side_by_side([0.08, 0.08, 0.1], [0.08, 0.08, 0.1])


def test_segmentation_asks_the_depth_judge_about_a_box_seen_behind_a_box():
    # one colour, 3 cm apart in depth: the far box's top rises over the near one in the image,
    # so the two border along a depth step only (as a handle's lever over its rosette)
    grey = (0.5, 0.5, 0.55)
    scene = Scene(shapes=[Box((0.0, -0.05), (0.08, 0.05, 0.08), 0.0, grey),
                          Box((0.0, 0.03), (0.08, 0.05, 0.14), 0.0, grey)])
    frame, _, _ = render_scene(scene)
    cfg = PerceptionConfig(depth_join="off")
    assert PerceptionConfig().depth_join == "learned"
    today = perceive_geometric(frame, cfg, complete=False)
    asked = []

    def yes(view, pairs):
        asked.append(len(pairs))
        return np.ones(len(pairs), bool)

    joined = perceive_geometric(frame, cfg, complete=False, depth_judge=yes)
    assert len(today.objects) == 2
    assert asked and len(joined.objects) == 1


def test_a_part_stacked_on_the_other_never_joins_whatever_the_judge_says():
    rng = np.random.default_rng(3)
    base = rng.uniform([-0.07, -0.05, 0.0], [0.07, 0.05, 0.05], (600, 3))
    on_top = rng.uniform([-0.03, -0.03, 0.05], [0.03, 0.03, 0.1], (300, 3))
    beside = rng.uniform([0.08, -0.03, 0.0], [0.14, 0.03, 0.05], (300, 3))
    normals = np.tile([0.0, 0.0, 1.0], (1200, 1))
    view = PartView(np.repeat([0, 1, 2], [600, 300, 300]), np.concatenate([base, on_top, beside]),
                    np.full((1200, 3), 0.6), normals, np.zeros((0, 2), np.int64), np.arange(1200))
    allowed = learned_depth_judge(AlwaysOneJudge())(view, np.array([[0, 1], [0, 2]]))
    assert allowed.tolist() == [False, True]
