import dataclasses

import numpy as np
import pytest

from perception_scenes import Box, Cylinder, Scene, render_scene
from real2sim.config import PerceptionConfig
from real2sim.perception.backproject import backproject_depth
from real2sim.perception.boxes import fit_min_volume_box
from real2sim.perception.completion import (complete_geometric, complete_observed_only,
                                            occupied_points_table)
from real2sim.perception.plane import fit_support_plane
from real2sim.transforms import transform_points
from real2sim.perception.segment import segment_objects

CFG = PerceptionConfig()


def observe(scene: Scene):
    """The single object's observed points, its box, the table and the frame."""
    frame, _, _ = render_scene(scene)
    points, colors, idx = backproject_depth(frame)
    table = fit_support_plane(points, colors, frame, CFG)
    points_table = transform_points(table.table_from_cam, points)
    (members,) = segment_objects(points_table, colors, idx, table, frame, CFG)
    obj = points_table[members]
    return obj, fit_min_volume_box(obj), table, frame


def grid_volume(grid) -> float:
    return float((grid.occupancy > 0.5).sum()) * grid.voxel_size ** 3


def test_completion_fills_the_hidden_back_of_a_box(one_box):
    obj, box, table, frame = observe(one_box)
    true_volume = float(np.prod(one_box.shapes[0].extents))
    grid = complete_geometric(obj, box, table, frame, CFG)
    assert grid.occupancy.dtype == np.float32
    assert set(np.unique(grid.occupancy)) <= {0.0, 1.0}
    assert grid_volume(grid) == pytest.approx(true_volume, rel=0.25)
    # the far side from the camera is filled although no point was observed there
    completed = occupied_points_table(grid, box)
    cam_table = table.table_from_cam[:3, 3]
    dist = np.linalg.norm(completed - cam_table, axis=1)
    observed_far = np.linalg.norm(obj - cam_table, axis=1).max()
    assert (dist > observed_far).sum() > 0
    # margin voxels stay empty, so marching cubes can close the surface
    occ = grid.occupancy
    assert occ[0].sum() == occ[-1].sum() == occ[:, 0].sum() == occ[:, -1].sum() == 0


def test_grid_is_in_the_box_frame_and_centred(one_box):
    obj, box, table, frame = observe(one_box)
    grid = complete_geometric(obj, box, table, frame, CFG)
    shape = np.array(grid.occupancy.shape)
    np.testing.assert_allclose(grid.origin_box, -(shape - 1) / 2 * grid.voxel_size)
    assert np.all(shape * grid.voxel_size >= box.extents)
    assert grid.voxel_size == pytest.approx(CFG.completion_voxel_m)


def test_free_space_carves_a_wrong_box():
    scene = Scene(shapes=[Box((0.0, 0.0), (0.06, 0.06, 0.06), 0.0, (0.9, 0.2, 0.2))])
    obj, box, table, frame = observe(scene)
    # a box twice too wide: the camera saw the table through the extra half
    wide = dataclasses.replace(box, extents=box.extents * np.array([2.0, 1.0, 1.0]))
    grid = complete_geometric(obj, wide, table, frame, CFG)
    assert grid_volume(grid) == pytest.approx(0.06 ** 3, rel=0.3)


def test_mirror_symmetry_carves_hidden_corners_of_a_cylinder():
    scene = Scene(shapes=[Cylinder((0.0, 0.02), 0.035, 0.08, (0.2, 0.3, 0.9))])
    obj, box, table, frame = observe(scene)
    true_volume = np.pi * 0.035 ** 2 * 0.08
    plain = grid_volume(complete_geometric(obj, box, table, frame, CFG))
    mirrored = grid_volume(complete_geometric(
        obj, box, table, frame, dataclasses.replace(CFG, mirror_symmetry=True)))
    assert abs(mirrored - true_volume) < abs(plain - true_volume)
    assert mirrored == pytest.approx(true_volume, rel=0.25)


def test_observed_only_is_the_extruded_hull(one_box):
    obj, box, _, _ = observe(one_box)
    grid = complete_observed_only(obj, box, CFG)
    assert grid_volume(grid) == pytest.approx(np.prod(one_box.shapes[0].extents), rel=0.3)
    # only a top face was seen: the hull is extruded down to the table
    rng = np.random.default_rng(0)
    top = np.c_[rng.random((300, 2)) * 0.06, np.full(300, 0.05)]
    prism = complete_observed_only(top, fit_min_volume_box(top), CFG)
    assert grid_volume(prism) == pytest.approx(0.06 * 0.06 * 0.05, rel=0.2)
