"""Pieces of one surface split by depth holes are joined (perception/holes.py)."""
import dataclasses

import numpy as np

from perception_scenes import Box, Scene, render_scene
from real2sim.config import PerceptionConfig
from real2sim.perception.geometric import perceive_geometric
from real2sim.perception.holes import bridge_depth_holes

BLACK = (0.05, 0.05, 0.06)


def _with_holes(scene: Scene, shape_id: int, bands: int = 2, blotches: int = 12):
    """The scene's frame with blotches 5-8 px wide and `bands` 4-px bands (9 mm at this focal length) across the length
    of shape `shape_id` without depth (a dark material), and the gt labels."""
    frame, gt, _ = render_scene(scene, noise_m=0.001)
    depth = frame.depth_m.copy()
    mask = gt == shape_id
    rows, cols = np.nonzero(mask)
    rng = np.random.default_rng(0)
    yy, xx = np.ogrid[:depth.shape[0], :depth.shape[1]]
    for _ in range(blotches):
        k = rng.integers(len(rows))
        depth[((yy - rows[k]) ** 2 + (xx - cols[k]) ** 2 <= rng.uniform(2.5, 4) ** 2) & mask] = 0
    for c in np.percentile(cols, np.linspace(0, 100, bands + 2)[1:-1]).astype(int):
        band = np.zeros_like(mask)
        band[:, c - 2:c + 2] = True
        depth[band & mask] = 0.0
    return dataclasses.replace(frame, depth_m=depth), gt


def test_a_black_box_that_lost_its_depth_in_bands_is_one_object():
    scene = Scene(shapes=[Box((0.0, 0.0), (0.16, 0.05, 0.04), 20.0, BLACK),
                          Box((0.0, 0.12), (0.06, 0.06, 0.05), 0.0, (0.8, 0.2, 0.1))],
                  size=(320, 240), focal_px=280)
    frame, _ = _with_holes(scene, 1)
    result = perceive_geometric(frame, PerceptionConfig(), complete=False)
    assert len(result.objects) == 2
    assert sorted(round(float(o.box.extents.max()), 2) for o in result.objects) == [0.06, 0.16]


def test_two_black_boxes_a_hand_apart_stay_two_objects():
    # the same holes, but the pieces are 4 cm apart in 3D: no hole hides that much
    scene = Scene(shapes=[Box((-0.05, 0.0), (0.06, 0.05, 0.04), 0.0, BLACK),
                          Box((0.05, 0.0), (0.06, 0.05, 0.04), 0.0, BLACK)],
                  size=(320, 240), focal_px=280)
    frame, gt = _with_holes(scene, 1, bands=0)
    depth = frame.depth_m.copy()
    between = np.zeros_like(gt, bool)  # the table between them reads no depth either
    rows, cols = np.nonzero(gt > 0)
    between[rows.min():rows.max() + 1, cols.min():cols.max() + 1] = True
    depth[between & (gt == 0)] = 0.0
    result = perceive_geometric(dataclasses.replace(frame, depth_m=depth), PerceptionConfig(),
                                complete=False)
    assert len(result.objects) == 2



def _two_pieces_across_a_hole(gap_m: float):
    """Labels 0 and 1 of two dark 10 x 10 px patches side by side in a 12 x 26 image, 4 px
    without depth between them, their facing edges gap_m apart in 3D."""
    shape = (12, 26)
    no_depth = np.zeros(shape, bool)
    no_depth[1:11, 11:15] = True
    rows, cols = np.mgrid[1:11, 1:11]
    left = rows * shape[1] + cols
    right = left + 14
    pixels = np.concatenate([left.ravel(), right.ravel()])
    x = np.concatenate([cols.ravel() * 0.001, 0.009 + gap_m + (cols.ravel() - 1) * 0.001])
    points = np.column_stack([x, np.concatenate([rows.ravel(), rows.ravel()]) * 0.001,
                              np.full(len(x), 0.03)])
    labels = np.repeat([0, 1], 100)
    colors = np.full((200, 3), 0.05)
    return labels, points, colors, pixels, no_depth.ravel(), shape


def test_pieces_that_nearly_touch_were_split_by_the_edge_test_not_by_the_hole():
    # 6 mm apart: the hole hid the surface between them; 1 mm apart: the edge test itself
    # (a crease, a depth step between touching objects) kept them apart
    assert len(np.unique(bridge_depth_holes(*_two_pieces_across_a_hole(0.006)))) == 1
    assert len(np.unique(bridge_depth_holes(*_two_pieces_across_a_hole(0.001)))) == 2
