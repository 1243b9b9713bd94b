"""Each depth-noise switch changes only what it should."""
import dataclasses

import numpy as np

from real2sim.synth.config import SynthConfig
from real2sim.synth.noise import corrupt_depth, find_depth_edges

OFF = SynthConfig(noise_axial=False, noise_edges=False, noise_holes=False, noise_quantise=False)
FX = 150.0


def _depth():
    """(120, 160): a table at 0.8 m with a box at 0.6 m and a no-data corner."""
    depth = np.full((120, 160), 0.8, np.float32)
    depth[40:80, 60:110] = 0.6
    depth[:10, :10] = 0.0
    return depth


def _only(**switch):
    return dataclasses.replace(OFF, **switch)


def test_all_off_is_identity():
    depth = _depth()
    assert np.array_equal(corrupt_depth(depth, FX, 0, OFF), depth)


def test_axial_changes_valid_pixels_only_and_grows_with_depth():
    depth = _depth()
    out = corrupt_depth(depth, FX, 1, _only(noise_axial=True))
    assert np.all(out[depth == 0] == 0) and np.all(out[depth > 0] > 0)
    diff = out - depth
    near, far = diff[45:75, 65:105], diff[90:, :]
    assert 0.5 * 0.0025 * 0.36 < near.std() < 1.5 * 0.0025 * 0.36
    assert far.std() > 1.4 * near.std()  # 0.8^2 / 0.6^2 = 1.78


def test_edges_change_only_edge_pixels():
    depth = _depth()
    edge, _ = find_depth_edges(depth, SynthConfig().edge_jump_m)
    out = corrupt_depth(depth, FX, 2, _only(noise_edges=True))
    changed = out != depth
    assert changed.any() and not np.any(changed & ~edge)
    assert np.any(out[changed] == 0)  # dropped
    flying = changed & (out > 0)
    assert np.any(flying) and np.all((out[flying] >= 0.6) & (out[flying] <= 0.8))


def test_holes_only_zero_pixels():
    depth = _depth()
    out = corrupt_depth(depth, FX, 3, _only(noise_holes=True, holes_per_image=400.0))
    changed = out != depth
    assert changed.any() and np.all(out[changed] == 0)


def test_quantise_rounds_within_half_a_step():
    depth = _depth() + np.linspace(0, 0.01, 160, dtype=np.float32)[None, :]
    depth[:10, :10] = 0.0
    out = corrupt_depth(depth, FX, 4, _only(noise_quantise=True))
    valid = depth > 0
    step = depth ** 2 * 0.08 / (FX * 0.05)  # stereo depth step
    assert np.all(np.abs(out - depth)[valid] <= step[valid] / 2 + 0.0005 + 1e-5)
    assert np.allclose(out[valid] * 1000, np.round(out[valid] * 1000), atol=1e-3)  # whole mm
    assert np.all(out[~valid] == 0)
    assert len(np.unique(out[valid])) < len(np.unique(depth[valid]))


def test_switching_one_part_keeps_the_others_draws():
    depth = _depth()
    cfg_all = SynthConfig()
    with_holes = corrupt_depth(depth, FX, 5, cfg_all)
    without = corrupt_depth(depth, FX, 5, dataclasses.replace(cfg_all, noise_holes=False))
    same = (with_holes != 0) & (without != 0)
    assert np.array_equal(with_holes[same], without[same])
    assert np.array_equal(corrupt_depth(depth, FX, 5, cfg_all), with_holes)  # deterministic
