"""Tests of real2sim.io.frame: one RGB-D frame with scale precedence, range and size checks."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from PIL import Image

from real2sim.config import InputConfig
from real2sim.errors import ConfigError, DepthError, InputFileError
from real2sim.io.frame import (choose_downsample_factor, downsample_color, downsample_depth,
                               load_frame)

CFG = InputConfig()


def test_capture_loads(capture, samples):
    frame = load_frame(capture / "color.png", capture / "depth.png", None, None, CFG)
    assert frame.color.shape == (48, 64, 3) and frame.color.dtype == np.uint8
    assert frame.depth_m.shape == (48, 64) and frame.depth_m.dtype == np.float32
    np.testing.assert_allclose(frame.depth_m, samples.plane_depth_mm() * 0.001, rtol=1e-6)
    assert frame.intrinsics.fx == 55.0 and frame.scene_from_cam is None
    assert frame.downsample_factor == 1


def test_depth_scale_precedence(capture, samples):
    # Raw values of 6000-8000 units: 0.6-0.8 m at 1e-4, 6-8 m (beyond max_depth_m) at 1e-3.
    samples.write_depth_png(capture / "depth.png", samples.plane_depth_mm() * 10)
    cfg = dataclasses.replace(CFG, max_depth_m=10.0)
    color, depth = capture / "color.png", capture / "depth.png"
    assert np.median(load_frame(color, depth, None, None, cfg).depth_m) == pytest.approx(7.0, 0.01)
    samples.write_camera(capture / "camera.json", depth_scale=0.0001)
    assert np.median(load_frame(color, depth, None, None, cfg).depth_m) == pytest.approx(0.7, 0.01)
    explicit = load_frame(color, depth, None, None, cfg, depth_scale=0.00025)
    assert np.median(explicit.depth_m) == pytest.approx(1.75, 0.01)


def test_preset_camera_uses_config_scale(tmp_path, samples):
    samples.write_color(tmp_path / "color.png", 48, 64)
    samples.write_depth_png(tmp_path / "depth.png", samples.plane_depth_mm(48, 64))
    frame = load_frame(tmp_path / "color.png", tmp_path / "depth.png", "kinect_v1", None, CFG)
    assert frame.intrinsics.fx == pytest.approx(52.5)  # 525 px at 640 wide, scaled to 64


def test_size_mismatch(capture, samples):
    samples.write_depth_png(capture / "depth.png", samples.plane_depth_mm(24, 32))
    with pytest.raises(InputFileError, match="is 64x48 but .*depth.png is 32x24; colour and "
                       "depth must be registered and the same size") as info:
        load_frame(capture / "color.png", capture / "depth.png", None, None, CFG)
    assert info.value.exit_code == 3


def test_out_of_range_depth_becomes_invalid(capture, samples):
    mm = samples.plane_depth_mm()
    mm[0, :3] = [50, 5000, 65535]  # below min, beyond max, saturated
    samples.write_depth_png(capture / "depth.png", mm)
    frame = load_frame(capture / "color.png", capture / "depth.png", None, None, CFG)
    assert (frame.depth_m[0, :3] == 0).all() and (frame.depth_m[1:] > 0).all()


def test_too_few_valid_pixels(capture, samples):
    mm = np.full((48, 64), 9000, np.uint16)  # all beyond 3 m ...
    mm[0, :10] = 700  # ... but for 10 of 3072 pixels (0.33 %)
    samples.write_depth_png(capture / "depth.png", mm)
    with pytest.raises(DepthError, match=r"only 0.33% of pixels have depth within \[0.1, 3\] m"):
        load_frame(capture / "color.png", capture / "depth.png", None, None, CFG)


def test_bad_input_config(capture):
    with pytest.raises(ConfigError, match="min_depth_m"):
        load_frame(capture / "color.png", capture / "depth.png", None, None,
                   dataclasses.replace(CFG, min_depth_m=2.0, max_depth_m=1.0))


def test_extrinsics_are_attached(capture):
    pose = np.eye(4)
    pose[2, 3] = 0.7
    (capture / "pose.json").write_text(json.dumps({"world_from_camera": pose.tolist()}))
    frame = load_frame(capture / "color.png", capture / "depth.png", None,
                       str(capture / "pose.json"), CFG)
    np.testing.assert_allclose(frame.scene_from_cam, pose)


def test_large_image_is_reduced_by_integer_factor(tmp_path, samples):
    color = samples.write_color(tmp_path / "color.png", 50, 70)  # 70 > 32: factor 3, crop 1
    samples.write_depth_png(tmp_path / "depth.png", samples.plane_depth_mm(50, 70))
    samples.write_camera(tmp_path / "camera.json", width=70, height=50)
    cfg = dataclasses.replace(CFG, max_image_side_px=32)
    frame = load_frame(tmp_path / "color.png", tmp_path / "depth.png", None, None, cfg)
    assert frame.downsample_factor == 3
    assert frame.color.shape == (16, 23, 3) and frame.depth_m.shape == (16, 23)
    assert frame.intrinsics.width == 23 and frame.intrinsics.height == 16
    assert frame.intrinsics.fx == pytest.approx(55.0 / 3)
    assert frame.intrinsics.cx == pytest.approx((34.5 + 0.5) / 3 - 0.5)
    np.testing.assert_array_equal(frame.color[0, 0], np.floor(color[:3, :3].mean(axis=(0, 1)) + 0.5))


def test_choose_downsample_factor():
    assert choose_downsample_factor(480, 640, 1280) == 1
    assert choose_downsample_factor(1536, 2048, 1280) == 2
    assert choose_downsample_factor(3072, 4096, 1280) == 4
    assert choose_downsample_factor(2160, 3840, 1280) == 3


def test_downsample_depth_never_mixes_invalid_zeros():
    depth = np.array([[0.0, 0.8, 0.0, 0.0],
                      [0.9, 0.0, 0.0, 0.0]], np.float32)
    expected = np.array([[0.8, 0.0]], np.float32)
    np.testing.assert_array_equal(downsample_depth(depth, 2), expected)


def test_downsample_color_rounds_area_average():
    color = np.zeros((2, 2, 3), np.uint8)
    color[0, 0] = [1, 2, 255]
    np.testing.assert_array_equal(downsample_color(color, 2), [[[0, 1, 64]]])


def test_real_captures_round_trip(real_capture_dirs):
    for folder in real_capture_dirs:
        frame = load_frame(folder / "color.png", folder / "depth.png", None, None, CFG)
        raw_mm = np.asarray(Image.open(folder / "depth.png")).astype(np.float64)
        expected = np.where((raw_mm >= 100) & (raw_mm <= 3000), raw_mm / 1000, 0)
        np.testing.assert_allclose(frame.depth_m, expected, atol=1e-6)
        assert frame.color.shape == (480, 640, 3) and frame.downsample_factor == 1
        assert 0.5 < (frame.depth_m > 0).mean() <= 1.0, folder.name
        half = load_frame(folder / "color.png", folder / "depth.png", None, None,
                          dataclasses.replace(CFG, max_image_side_px=320))
        assert half.downsample_factor == 2 and half.depth_m.shape == (240, 320)
        assert half.intrinsics.fx == pytest.approx(frame.intrinsics.fx / 2)
