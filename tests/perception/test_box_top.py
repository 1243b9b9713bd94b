import dataclasses

import numpy as np
from perception_scenes import Box, Scene, render_scene

from real2sim.backends import perceive_geometric_completed
from real2sim.config import BuildConfig
from real2sim.perception.box_top import lower_box_tops, lowered_top
from real2sim.perception.boxes import fit_min_volume_box
from real2sim.types import ObjectEstimate, OccupancyGrid, OrientedBox


def _noisy_box_points(height=0.03, sigma=0.001, seed=0):
    """A 10 x 6 cm box `height` tall on the table: its top face seen with sensor noise, two
    side faces exact."""
    rng = np.random.default_rng(seed)
    top = np.c_[rng.uniform(-0.05, 0.05, 2000), rng.uniform(-0.03, 0.03, 2000),
                height + rng.normal(0.0, sigma, 2000)]
    side = np.c_[rng.uniform(-0.05, 0.05, 400), np.full(400, -0.03),
                 rng.uniform(0.0, height, 400)]
    end = np.c_[np.full(300, 0.05), rng.uniform(-0.03, 0.03, 300), rng.uniform(0.0, height, 300)]
    return np.vstack([top, side, end])


def _grid_for(box: OrientedBox) -> OccupancyGrid:
    occupancy = np.random.default_rng(1).uniform(0, 1, (5, 4, 3)).astype(np.float32)
    return OccupancyGrid(occupancy, -0.5 * np.asarray(box.extents), 0.004)


def _centres_table(box: OrientedBox, grid: OccupancyGrid) -> np.ndarray:
    return grid.centers_box() @ np.asarray(box.rotation).T + np.asarray(box.center)


def test_a_noisy_flat_top_is_lowered_to_the_true_top_and_the_grid_stays_put():
    points = _noisy_box_points()
    box = fit_min_volume_box(points, upright=True)
    fitted_top = box.center[2] + box.extents[2] / 2
    assert fitted_top - 0.03 > 0.0025  # the enclosing box rides the highest noisy return
    grid = _grid_for(box)
    moved, moved_grid = lowered_top(box, grid, points[:, 2], 99.0)
    top = moved.center[2] + moved.extents[2] / 2
    # the 99th percentile of a fully seen top face is ~2 sigma over it, the maximum ~3.5
    assert 0.03 < top < 0.03 + 0.7 * (fitted_top - 0.03)
    assert abs((moved.center[2] - moved.extents[2] / 2) - (box.center[2] - box.extents[2] / 2)) \
        < 1e-9  # the bottom stays on the table
    np.testing.assert_allclose(_centres_table(moved, moved_grid), _centres_table(box, grid),
                               atol=1e-9)
    np.testing.assert_array_equal(moved_grid.occupancy, grid.occupancy)


def test_boxes_left_alone():
    points = _noisy_box_points()
    box = fit_min_volume_box(points, upright=True)
    grid = _grid_for(box)
    # a top the completion set, well above every observed point (a hidden top)
    tall = OrientedBox(box.center + [0, 0, 0.01], box.rotation, box.extents + [0, 0, 0.02])
    assert lowered_top(tall, grid, points[:, 2], 99.0)[0] is tall
    # a tilted box
    c, s = np.cos(0.3), np.sin(0.3)
    tilted = OrientedBox(box.center, np.array([[1, 0, 0], [0, c, -s], [0, s, c]]), box.extents)
    assert lowered_top(tilted, grid, points[:, 2], 99.0)[0] is tilted
    # quantile 100: every box as fitted, the carving kept for the fallback too
    obj = ObjectEstimate(points_table=points, colors=np.zeros_like(points),
                         pixel_indices=np.arange(len(points)), box=box, grid=grid,
                         carved=(box, grid))
    lower_box_tops([obj], 100.0)
    assert obj.box is box and obj.carved[0] is box
    lower_box_tops([obj], 99.0)
    assert obj.box.extents[2] < box.extents[2] and obj.carved[0].extents[2] < box.extents[2]


def test_a_build_lowers_a_rendered_boxs_top_by_default():
    frame, _, _ = render_scene(Scene(shapes=[Box((0.0, 0.0), (0.10, 0.06, 0.04), 20.0,
                                                 (0.2, 0.4, 0.8))]), noise_m=0.0015, seed=1)
    cfg = BuildConfig()
    fitted = dataclasses.replace(cfg, perception=dataclasses.replace(cfg.perception,
                                                                      box_top_quantile=100.0))

    def top_and_bottom(build_cfg):
        (obj,) = perceive_geometric_completed(frame, build_cfg).objects
        return (obj.box.center[2] + obj.box.extents[2] / 2,
                obj.box.center[2] - obj.box.extents[2] / 2)

    top, bottom = top_and_bottom(cfg)
    fitted_top, fitted_bottom = top_and_bottom(fitted)
    assert fitted_top - 0.04 > 0.002  # the enclosing box rides the top face's noise
    assert 0.04 < top < fitted_top - 0.0005  # lowered towards the true top, not into the box
    assert abs(bottom - fitted_bottom) < 1e-9
