"""The boundary split (perception/boundary_split.py): what the edge features see, how a
component is split at strong edges and when it is not, and that the segmentation asks both
judges."""
from __future__ import annotations

import numpy as np
from perception_scenes import Box, Scene, render_scene, strip_grid

from real2sim.config import PerceptionConfig
from real2sim.perception.boundary_split import (EDGE_FEATURE_NAMES, edge_features,
                                                split_at_boundaries, unit_steps)
from real2sim.perception.geometric import perceive_geometric

SHAPE = (20, 40)  # strip_grid's rows, and two strips of 20 columns


def _split(widths, seam_score, sized=lambda idx: len(idx) >= 50):
    _, edges, seam = strip_grid(widths)
    labels = np.zeros(20 * sum(widths), np.int64)  # one component today
    score = np.where(seam, seam_score, 0.01)
    pixels = np.arange(len(labels))
    return split_at_boundaries(labels, edges, score, pixels, (20, sum(widths)), sized), \
        edges, seam


def test_only_horizontal_and_vertical_neighbours_are_scored():
    edges = np.array([[0, 1], [0, 40], [0, 41], [0, 2]])  # right, down, diagonal, 2 right
    assert unit_steps(edges, np.arange(100), 40).tolist() == [[0, 1], [0, 40]]


def test_a_line_of_strong_edges_splits_a_component_in_two():
    (labels, border), edges, seam = _split([20, 20], 0.99)
    assert len(np.unique(labels)) == 2
    assert sorted(map(tuple, border)) == sorted(map(tuple, edges[seam]))
    left = labels.reshape(SHAPE)[:, :20]
    assert len(np.unique(left)) == 1 and not np.isin(left, labels.reshape(SHAPE)[:, 20:]).any()


def test_a_weak_line_or_a_small_side_leaves_the_component_whole():
    (labels, border), _, _ = _split([20, 20], 0.6)  # seeds on both sides, a border under 0.85
    assert len(np.unique(labels)) == 1 and len(border) == 0
    (labels, _), _, _ = _split([30, 10], 0.99, sized=lambda idx: len(idx) >= 300)
    assert len(np.unique(labels)) == 1  # the 200-point side is no object: it joins back


def test_the_wider_baseline_sees_a_colour_step_two_pixels_beyond_the_edge():
    rows, cols = np.mgrid[0:5, 0:20]
    colors = np.where((cols >= 11).reshape(-1, 1), [0.9, 0.1, 0.1], [0.1, 0.1, 0.9])
    pts = np.stack([cols.ravel() * 0.002, rows.ravel() * 0.002, np.full(100, 0.05)], 1)
    normals = np.tile([0.0, 0.0, 1.0], (100, 1))
    edge = np.array([[8, 9]])  # columns 8 -> 9 of row 0: beyond them 6 and 11 (2 px) or 4, 13
    f = edge_features(pts, colors, normals, np.arange(100), (5, 20), edge, 0.012,
                      np.array([0.0, -0.4, 0.4]))
    named = dict(zip(EDGE_FEATURE_NAMES, f[0]))
    assert f.shape == (1, len(EDGE_FEATURE_NAMES))
    assert named["rgb"] == 0.0 and named["rgb_2"] > 1.0 and named["rgb_4"] > 1.0
    assert named["valid_2"] == 1.0 and named["length"] < 0.2


def test_segmentation_splits_where_the_edge_judge_says_and_asks_the_pair_judge():
    scene = Scene(shapes=[Box((0.0, 0.0), (0.16, 0.07, 0.06), 0.0, (0.5, 0.5, 0.55))])
    frame, _, _ = render_scene(scene)
    assert PerceptionConfig().boundary_split == "off"
    cfg = PerceptionConfig(depth_join="off")  # the depth judge would join the box's halves
    today = perceive_geometric(frame, cfg, complete=False)
    assert len(today.objects) == 1
    middle = int(np.median(today.objects[0].pixel_indices % frame.depth_m.shape[1]))

    def cut_at_the_middle(pts, cols, normals, pixels, shape, kept, distance, camera):
        column = pixels[kept] % shape[1]
        return np.where((column.min(axis=1) < middle) & (column.max(axis=1) >= middle),
                        0.99, 0.01)

    asked = []

    def judge(answer):
        def decide(view, pairs):
            asked.append(len(pairs))
            return np.full(len(pairs), answer)
        return decide

    apart = perceive_geometric(frame, cfg, complete=False, boundary_edge_judge=cut_at_the_middle,
                               boundary_judge=judge(False))
    joined = perceive_geometric(frame, cfg, complete=False, boundary_edge_judge=cut_at_the_middle,
                                boundary_judge=judge(True))
    assert len(apart.objects) == 2 and len(joined.objects) == 1 and asked == [1, 1]
