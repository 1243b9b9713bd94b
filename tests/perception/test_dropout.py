"""Depth a dark object dropped is filled from its own scattered returns (perception/dropout.py)."""
import dataclasses

import numpy as np
from scipy import ndimage

from perception_scenes import Box, Cylinder, Scene, render_scene
from real2sim.config import PerceptionConfig
from real2sim.perception.backproject import backproject_depth
from real2sim.perception.dropout import fill_dropout, join_within_regions
from real2sim.perception.geometric import perceive_geometric
from real2sim.perception.plane import fit_support_plane

BLACK = (0.04, 0.04, 0.05)
SCENE = Scene(shapes=[Cylinder((0.0, 0.02), 0.035, 0.11, BLACK),
                      Box((0.12, 0.0), (0.06, 0.05, 0.05), 0.0, (0.8, 0.2, 0.1))],
              size=(320, 240), focal_px=280)


def _dropped(mask: np.ndarray, keep: float, seed: int = 0) -> np.ndarray:
    """(H, W) bool: the pixels of mask that lose their depth, all but `keep` of them, in
    blotches (a smooth random field, as the synthetic sensor drops a dark material)."""
    rng = np.random.default_rng(seed)
    h, w = mask.shape
    field = ndimage.zoom(rng.random((h // 6 + 2, w // 6 + 2)), 6, order=1)[:h, :w]
    return mask & (field > np.quantile(field[mask], keep))


def _frame(keep: float):
    frame, gt, _ = render_scene(SCENE, noise_m=0.001)
    depth = frame.depth_m.copy()
    depth[_dropped(gt == 1, keep)] = 0.0
    return dataclasses.replace(frame, depth_m=depth), gt


def _fill(frame):
    """fill_dropout on the frame with its support plane, as perceive_geometric calls it."""
    points, colors, pixels = backproject_depth(frame)
    table = fit_support_plane(points, colors, frame, PerceptionConfig())
    return fill_dropout(frame, table, points, pixels)


def test_a_black_can_that_kept_a_tenth_of_its_depth_is_found_at_its_size():
    frame, _ = _frame(keep=0.1)
    on = perceive_geometric(frame, PerceptionConfig(), complete=False)
    off = perceive_geometric(frame, PerceptionConfig(fill_dropout=False), complete=False)
    assert len(off.objects) == 1  # without the fill the can is lost
    assert len(on.objects) == 2
    can = min(on.objects, key=lambda o: abs(o.box.center[0]))
    assert abs(float(can.box.extents[2]) - 0.11) < 0.01
    assert abs(float(np.sort(can.box.extents[:2])[-1]) - 0.07) < 0.012


def test_filled_depth_lies_on_the_surface_it_replaces():
    frame, gt = _frame(keep=0.1)
    truth, _, _ = render_scene(SCENE)
    filled_frame, filled, regions = _fill(frame)
    missing = (frame.depth_m.reshape(-1) == 0) & (gt.reshape(-1) == 1)
    assert np.isin(filled, np.flatnonzero(missing)).mean() > 0.95  # the can's own pixels
    assert np.isin(np.flatnonzero(missing), filled).mean() > 0.9
    assert (gt.reshape(-1)[regions > 0] == 1).mean() > 0.9  # the region is the can's
    error = filled_frame.depth_m.reshape(-1)[filled] - truth.depth_m.reshape(-1)[filled]
    assert np.median(np.abs(error)) < 0.005


def test_a_hole_in_the_table_and_lines_along_edges_are_left_empty():
    frame, gt, _ = render_scene(SCENE, noise_m=0.001)
    depth = frame.depth_m.copy()
    table_hole = np.zeros_like(gt, bool)
    table_hole[170:215, 30:90] = True  # in front of the objects, on the table only
    assert not (table_hole & (gt > 0)).any()
    depth[_dropped(table_hole, 0.1, seed=1)] = 0.0
    edges = ndimage.binary_dilation(gt > 0) & ~ndimage.binary_erosion(gt > 0)
    depth[edges] = 0.0  # 1-2 px lines of no depth around both objects
    frame = dataclasses.replace(frame, depth_m=depth)
    _, filled, regions = _fill(frame)
    assert len(filled) == 0 and not regions.any()


def test_pieces_inside_one_filled_region_are_one_object_and_others_stay_apart():
    labels = np.array([0, 0, 1, 1, 1, 2, 2, 3])
    pixels = np.arange(8)
    regions = np.array([1, 1, 1, 1, 0, 0, 2, 2])  # piece 1 mostly in region 1, 2 half in 2
    joined = join_within_regions(labels, pixels, regions)
    assert list(joined) == [0, 0, 0, 0, 0, 2, 2, 2]
    assert list(join_within_regions(labels, pixels, np.zeros(8, np.int32))) == list(labels)
