"""Tests of real2sim.io.camera: intrinsics files and presets, depth_scale, extrinsics."""
from __future__ import annotations

import json
import logging
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from real2sim.errors import CameraError, Real2SimError
from real2sim.io.camera import (FOV_RANGE_DEG, PRESETS, find_camera_file, load_extrinsics,
                                load_intrinsics, read_depth_scale)

FUZZ = settings(max_examples=50, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def write_json(path, data):
    path.write_text(json.dumps(data))
    return path


# ---- intrinsics files ---------------------------------------------------------------------

def test_fx_fy_cx_cy_json(tmp_path, samples):
    samples.write_camera(tmp_path / "cam.json")
    intr = load_intrinsics(str(tmp_path / "cam.json"), tmp_path / "color.png", 64, 48)
    assert (intr.fx, intr.fy, intr.cx, intr.cy, intr.width, intr.height) == (
        55.0, 55.0, 31.5, 23.5, 64, 48)


@pytest.mark.parametrize("k", [
    [[55.0, 0, 31.5], [0, 56.0, 23.5], [0, 0, 1]],
    [55.0, 0, 31.5, 0, 56.0, 23.5, 0, 0, 1],
])
def test_k_matrix_nested_or_flat(tmp_path, k):
    write_json(tmp_path / "cam.json", {"K": k})
    intr = load_intrinsics(str(tmp_path / "cam.json"), tmp_path / "c.png", 64, 48)
    assert (intr.fx, intr.fy, intr.cx, intr.cy) == (55.0, 56.0, 31.5, 23.5)


def test_ros_camera_info_yaml(tmp_path):
    (tmp_path / "info.yaml").write_text(
        "image_width: 128\nimage_height: 96\ncamera_name: rgb\n"
        "k: [110.0, 0.0, 63.5, 0.0, 110.0, 47.5, 0.0, 0.0, 1.0]\n"
        "distortion_model: plumb_bob\nd: [0, 0, 0, 0, 0]\n")
    intr = load_intrinsics(str(tmp_path / "info.yaml"), tmp_path / "c.png", 128, 96)
    assert (intr.fx, intr.cx, intr.width) == (110.0, 63.5, 128)
    (tmp_path / "calib.yml").write_text(
        "image_width: 128\nimage_height: 96\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [110.0, 0.0, 63.5, 0.0, 110.0, 47.5, 0.0, 0.0, 1.0]\n")
    assert load_intrinsics(str(tmp_path / "calib.yml"), tmp_path / "c.png", 128, 96).fy == 110.0


def test_same_aspect_ratio_is_scaled_and_logged(tmp_path, samples, caplog):
    samples.write_camera(tmp_path / "cam.json", width=128, height=96)
    (tmp_path / "cam.json").write_text(json.dumps(
        {"fx": 110.0, "fy": 110.0, "cx": 63.5, "cy": 47.5, "width": 128, "height": 96}))
    with caplog.at_level(logging.WARNING):
        intr = load_intrinsics(str(tmp_path / "cam.json"), tmp_path / "c.png", 64, 48)
    assert (intr.fx, intr.cx, intr.cy, intr.width) == (55.0, 31.5, 23.5, 64)
    assert "scaled" in caplog.text


def test_other_aspect_ratio_is_an_error(tmp_path, samples):
    samples.write_camera(tmp_path / "cam.json", width=64, height=64)
    with pytest.raises(CameraError, match="64x64 but the image is 64x48, a different aspect"):
        load_intrinsics(str(tmp_path / "cam.json"), tmp_path / "c.png", 64, 48)


def test_beside_image_camera_then_intrinsics_json(tmp_path, samples):
    samples.write_camera(tmp_path / "intrinsics.json")
    assert find_camera_file(None, tmp_path / "color.png") == tmp_path / "intrinsics.json"
    assert load_intrinsics(None, tmp_path / "color.png", 64, 48).fx == 55.0
    samples.write_camera(tmp_path / "camera.json", fx=60.0, fy=60.0)
    assert load_intrinsics(None, tmp_path / "color.png", 64, 48).fx == 60.0


def test_no_intrinsics_is_never_guessed(tmp_path):
    with pytest.raises(CameraError, match=r"no intrinsics: pass --camera FILE or --camera "
                       r"PRESET \(known presets: azure_kinect, kinect_v1") as info:
        load_intrinsics(None, tmp_path / "color.png", 64, 48)
    assert info.value.exit_code == 5


@pytest.mark.parametrize("data, pattern", [
    ({"fx": 55.0, "fy": 55.0, "cx": 31.5}, "missing key.*cy"),
    ({"fx": "55", "fy": 55.0, "cx": 31.5, "cy": 23.5}, "'fx' must be a number"),
    ({"fx": True, "fy": 55.0, "cx": 31.5, "cy": 23.5}, "'fx' must be a number"),
    ({"focal": 55.0}, "no intrinsics found.*found keys: focal"),
    ({"K": [1, 2, 3]}, "'K' must have 9 numbers"),
    ({"K": [[55, 3, 31.5], [0, 55, 23.5], [0, 0, 1]]}, "not a pinhole matrix"),
    ({"fx": -55.0, "fy": 55.0, "cx": 31.5, "cy": 23.5}, "focal lengths must be positive"),
    ({"fx": 5.0, "fy": 5.0, "cx": 31.5, "cy": 23.5}, "horizontal field of view is 162"),
    ({"fx": 5000.0, "fy": 5000.0, "cx": 31.5, "cy": 23.5}, "field of view is 0.7 deg"),
    ({"fx": 55.0, "fy": 110.0, "cx": 31.5, "cy": 23.5}, "differ by more than"),
    ({"fx": 55.0, "fy": 55.0, "cx": 90.0, "cy": 23.5}, r"principal point \(90, 23.5\) lies"),
    ({"fx": 55.0, "fy": 55.0, "cx": 31.5, "cy": 23.5, "width": 64}, "both 'width' and"),
    ({"fx": 55.0, "fy": 55.0, "cx": 31.5, "cy": 23.5, "width": 6.5, "height": 4},
     "positive whole number"),
])
def test_malformed_or_implausible_files(tmp_path, data, pattern):
    path = write_json(tmp_path / "cam.json", data)
    with pytest.raises(CameraError, match=pattern) as info:
        load_intrinsics(str(path), tmp_path / "c.png", 64, 48)
    assert str(path) in str(info.value)


def test_unparseable_json_yaml_and_non_mapping(tmp_path):
    (tmp_path / "bad.json").write_text("{fx: 1,")
    with pytest.raises(CameraError, match="bad.json: camera file is not valid JSON"):
        load_intrinsics(str(tmp_path / "bad.json"), tmp_path / "c.png", 64, 48)
    (tmp_path / "bad.yaml").write_text("K: [1, 2\n  : :")
    with pytest.raises(CameraError, match="bad.yaml: camera file is not valid YAML"):
        load_intrinsics(str(tmp_path / "bad.yaml"), tmp_path / "c.png", 64, 48)
    (tmp_path / "list.json").write_text("[1, 2, 3]")
    with pytest.raises(CameraError, match="must hold a mapping"):
        load_intrinsics(str(tmp_path / "list.json"), tmp_path / "c.png", 64, 48)
    with pytest.raises(CameraError, match="missing.json: camera file does not exist"):
        load_intrinsics(str(tmp_path / "missing.json"), tmp_path / "c.png", 64, 48)


# ---- presets ------------------------------------------------------------------------------

def test_presets_are_case_insensitive_and_scaled(tmp_path):
    intr = load_intrinsics("RealSense-D435", tmp_path / "c.png", 640, 480)
    assert intr == PRESETS["realsense_d435"]
    half = load_intrinsics("kinect_v1", tmp_path / "c.png", 320, 240)
    assert half.fx == pytest.approx(262.5) and half.cx == pytest.approx(159.5)


def test_every_preset_is_plausible(tmp_path):
    for name, intr in PRESETS.items():
        loaded = load_intrinsics(name, tmp_path / "c.png", intr.width, intr.height)
        hfov = math.degrees(2 * math.atan(intr.width / (2 * loaded.fx)))
        assert 40 < hfov < 100, name


def test_preset_with_other_aspect_and_unknown_preset(tmp_path):
    with pytest.raises(CameraError, match="preset 'azure_kinect'.*1280x720 but the image is "
                       "640x480"):
        load_intrinsics("azure_kinect", tmp_path / "c.png", 640, 480)
    with pytest.raises(CameraError, match="neither a file nor a known preset; known presets: "
                       "azure_kinect, kinect_v1, kinect_v2, realsense_d415"):
        load_intrinsics("realsense_d999", tmp_path / "c.png", 640, 480)


# ---- depth_scale --------------------------------------------------------------------------

def test_read_depth_scale(tmp_path, samples):
    samples.write_camera(tmp_path / "a.json", depth_scale=0.00025)
    assert read_depth_scale(tmp_path / "a.json") == 0.00025
    samples.write_camera(tmp_path / "b.json")
    assert read_depth_scale(tmp_path / "b.json") is None
    assert read_depth_scale(None) is None
    samples.write_camera(tmp_path / "c.json", depth_scale=1000)
    with pytest.raises(CameraError, match="'depth_scale' 1000 must be in"):
        read_depth_scale(tmp_path / "c.json")


# ---- extrinsics ---------------------------------------------------------------------------

def rotation_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def make_pose() -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = rotation_z(0.3)
    pose[:3, 3] = [0.1, -0.2, 0.8]
    return pose


def test_extrinsics_json_list_mapping_and_npy(tmp_path):
    pose = make_pose()
    write_json(tmp_path / "a.json", pose.tolist())
    write_json(tmp_path / "b.json", {"world_from_camera": pose.tolist()})
    np.save(tmp_path / "c.npy", pose)
    for name in ("a.json", "b.json", "c.npy"):
        loaded = load_extrinsics(tmp_path / name)
        assert loaded.shape == (4, 4) and loaded.dtype == np.float64
        np.testing.assert_allclose(loaded, pose)


@pytest.mark.parametrize("edit, pattern", [
    (lambda m: m.__setitem__((3, 0), 0.5), r"last row must be \[0, 0, 0, 1\]"),
    (lambda m: m.__setitem__((slice(0, 3), slice(0, 3)), 2 * m[:3, :3]), "not orthonormal"),
    (lambda m: m.__setitem__((slice(0, 3), 2), -m[:3, 2]), "determinant -1"),
])
def test_extrinsics_must_be_rigid(tmp_path, edit, pattern):
    pose = make_pose()
    edit(pose)
    write_json(tmp_path / "e.json", {"world_from_camera": pose.tolist()})
    with pytest.raises(CameraError, match=pattern):
        load_extrinsics(tmp_path / "e.json")


def test_extrinsics_bad_files(tmp_path):
    np.save(tmp_path / "s.npy", np.eye(3))
    with pytest.raises(CameraError, match=r"\(4, 4\) numeric array, got \(3, 3\)"):
        load_extrinsics(tmp_path / "s.npy")
    write_json(tmp_path / "k.json", {"pose": np.eye(4).tolist()})
    with pytest.raises(CameraError, match="'world_from_camera'"):
        load_extrinsics(tmp_path / "k.json")
    with pytest.raises(CameraError, match="does not exist"):
        load_extrinsics(tmp_path / "none.json")
    bad = np.eye(4)
    bad[0, 3] = np.nan
    np.save(tmp_path / "n.npy", bad)
    with pytest.raises(CameraError, match="NaN or inf"):
        load_extrinsics(tmp_path / "n.npy")


def test_real_capture_intrinsics(real_capture_dirs):
    for folder in real_capture_dirs:
        intr = load_intrinsics(None, folder / "color.png", 640, 480)
        assert 600 < intr.fx < 630 and 600 < intr.fy < 630
        assert abs(intr.cx - 320) < 20 and abs(intr.cy - 240) < 20


# ---- fuzzing ------------------------------------------------------------------------------

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True)
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=10) | st.dictionaries(st.text(max_size=4), inner,
                                                                 max_size=4),
    max_leaves=20)
camera_keys = st.sampled_from(["fx", "fy", "cx", "cy", "width", "height", "K", "k",
                               "image_width", "image_height", "camera_matrix", "depth_scale"])


def assert_plausible_intrinsics(intr, width: int = 64, height: int = 48) -> None:
    """What load_intrinsics promises when it returns: the image's size, finite positive
    focal lengths with a field of view in FOV_RANGE_DEG and the principal point inside."""
    assert (intr.width, intr.height) == (width, height)
    values = np.array([intr.fx, intr.fy, intr.cx, intr.cy], float)
    assert np.isfinite(values).all() and intr.fx > 0 and intr.fy > 0
    lo, hi = FOV_RANGE_DEG
    for focal, side in ((intr.fx, width), (intr.fy, height)):
        assert lo <= math.degrees(2 * math.atan(side / (2 * focal))) <= hi
    assert 0 <= intr.cx <= width and 0 <= intr.cy <= height


def assert_rigid(matrix) -> None:
    """What load_extrinsics promises when it returns: a finite (4, 4) float64 rigid transform."""
    assert isinstance(matrix, np.ndarray) and matrix.shape == (4, 4)
    assert matrix.dtype == np.float64 and np.isfinite(matrix).all()
    np.testing.assert_allclose(matrix[3], [0.0, 0.0, 0.0, 1.0], atol=1e-6)
    rotation = matrix[:3, :3]
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-3)
    assert np.linalg.det(rotation) > 0


def assert_depth_scale(scale) -> None:
    """What read_depth_scale promises when it returns: None or metres per unit in (0, 1]."""
    assert scale is None or (isinstance(scale, float) and 0.0 < scale <= 1.0), scale


@FUZZ
@given(data=st.dictionaries(camera_keys, json_values, max_size=8))
def test_random_camera_dicts_raise_only_camera_errors(tmp_path, data):
    path = tmp_path / "cam.json"
    path.write_text(json.dumps(data))
    checks = ((lambda: load_intrinsics(str(path), tmp_path / "c.png", 64, 48),
               assert_plausible_intrinsics),
              (lambda: read_depth_scale(path), assert_depth_scale),
              (lambda: load_extrinsics(path), assert_rigid))
    for call, check in checks:
        try:
            value = call()
        except CameraError:
            continue
        check(value)
    if "depth_scale" not in data:
        assert read_depth_scale(path) is None


@FUZZ
@given(text=st.text(max_size=80), suffix=st.sampled_from([".json", ".yaml", ".txt"]))
def test_random_text_files_raise_only_real2sim_errors(tmp_path, text, suffix):
    path = tmp_path / f"cam{suffix}"
    path.write_text(text)
    try:
        intr = load_intrinsics(str(path), tmp_path / "c.png", 64, 48)
    except Real2SimError:
        return
    assert_plausible_intrinsics(intr)


@FUZZ
@given(fx=st.floats(1.0, 500.0), cx=st.floats(0.0, 64.0), cy=st.floats(0.0, 48.0))
def test_random_plausible_files_load_their_values(tmp_path, fx, cx, cy):
    # The other side of the fuzz tests above: a valid file comes back unchanged.
    write_json(tmp_path / "cam.json", {"fx": fx, "fy": fx, "cx": cx, "cy": cy})
    try:
        intr = load_intrinsics(str(tmp_path / "cam.json"), tmp_path / "c.png", 64, 48)
    except CameraError as exc:
        assert "field of view" in str(exc)  # the only check a focal in 1-500 px can fail
        return
    assert_plausible_intrinsics(intr)
    assert (intr.fx, intr.fy, intr.cx, intr.cy) == (fx, fx, cx, cy)
