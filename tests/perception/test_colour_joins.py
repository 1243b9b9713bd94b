"""Colour-split joins (perception/colour_joins.py): which components are candidates, how the
judge's answers are applied, and that the segmentation asks the judge."""
from __future__ import annotations

import numpy as np
from perception_scenes import (AlwaysOneJudge, Box, Scene, render_scene, side_by_side_view,
                               strip_grid)

from real2sim.config import PerceptionConfig
from real2sim.perception.colour_joins import colour_split_pairs, join_colour_splits
from real2sim.perception.geometric import perceive_geometric
from real2sim.perception.part_pairs import PartView


def test_candidates_border_along_colour_cuts_and_are_not_specks():
    labels, edges, colour_only = strip_grid([10, 10, 1, 10])  # strip 2: 20 points, a speck
    pairs = colour_split_pairs(labels, edges[colour_only])
    assert pairs.tolist() == [[0, 1]]
    short = colour_only & (np.arange(len(edges)) % 7 == 0)  # a few scattered cut edges
    assert len(colour_split_pairs(labels, edges[short])) == 0


def test_the_judge_decides_and_joins_are_transitive():
    labels, edges, colour_only = strip_grid([10, 10, 10])
    view = PartView(labels, np.zeros((len(labels), 3)), np.zeros((len(labels), 3)),
                    np.zeros((len(labels), 3)), edges, np.arange(len(labels)))
    asked = []

    def yes(v, pairs):
        asked.append(pairs.tolist())
        return np.ones(len(pairs), bool)

    joined = join_colour_splits(labels, view, edges[colour_only], yes)
    assert asked == [[[0, 1], [1, 2]]] and len(np.unique(joined)) == 1
    kept = join_colour_splits(labels, view, edges[colour_only],
                              lambda v, pairs: np.zeros(len(pairs), bool))
    assert np.array_equal(kept, labels)
    first = join_colour_splits(labels, view, edges[colour_only],
                               lambda v, pairs: (pairs == [0, 1]).all(axis=1))
    assert len(np.unique(first)) == 2 and first[labels == 0][0] == first[labels == 1][0]


def test_segmentation_asks_the_colour_judge_about_flush_boxes_of_two_colours():
    # two boxes of one height side by side, faces flush: the seam is a colour step alone
    scene = Scene(shapes=[Box((-0.03, 0.0), (0.06, 0.08, 0.06), 0.0, (0.85, 0.15, 0.1)),
                          Box((0.03, 0.0), (0.06, 0.08, 0.06), 0.0, (0.1, 0.2, 0.85))])
    frame, _, _ = render_scene(scene)
    cfg = PerceptionConfig()
    apart = perceive_geometric(frame, cfg, complete=False,
                               colour_judge=lambda v, pairs: np.zeros(len(pairs), bool))
    joined = perceive_geometric(frame, cfg, complete=False,
                                colour_judge=lambda v, pairs: np.ones(len(pairs), bool))
    assert len(apart.objects) == 2 and len(joined.objects) == 1


def test_a_container_wall_joins_nothing_whatever_the_judge_says():
    from real2sim.perception.colour_joins import learned_colour_judge
    rng = np.random.default_rng(0)
    # part 0: the four walls of a 30 cm bin, 8 cm tall; parts 1 and 2: two 5 cm blocks in it
    side = rng.uniform(-0.15, 0.15, 2000)
    height = rng.uniform(0.0, 0.08, 2000)
    which = rng.integers(0, 4, 2000)
    wall = np.stack([np.where(which < 2, side, np.where(which == 2, -0.15, 0.15)),
                     np.where(which < 2, np.where(which == 0, -0.15, 0.15), side), height], 1)
    blocks = [rng.uniform([x, -0.025, 0.0], [x + 0.05, 0.025, 0.05], (300, 3)) for x in
              (-0.06, 0.0)]
    points = np.concatenate([wall, *blocks])
    parts = np.repeat([0, 1, 2], [2000, 300, 300])
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    view = PartView(parts, points, rng.uniform(size=(len(points), 3)), normals,
                    np.zeros((0, 2), np.int64), np.arange(len(points)))
    allowed = learned_colour_judge(AlwaysOneJudge())(view, np.array([[0, 1], [1, 2]]))
    assert allowed.tolist() == [False, True]


def test_colours_beyond_any_one_object_pair_never_join():
    from real2sim.perception.colour_joins import learned_colour_judge

    def allowed(second_rgb):
        view = side_by_side_view([0.8, 0.1, 0.1], second_rgb)
        return bool(learned_colour_judge(AlwaysOneJudge())(view, np.array([[0, 1]]))[0])

    assert allowed([0.4, 0.05, 0.05])  # the same red in shadow
    assert not allowed([0.1, 0.2, 0.85])  # red against blue
