"""Offscreen render from input_camera reproduces the photo geometry; preview PNG layout."""
from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from PIL import Image

from real2sim.config import SceneConfig
from real2sim.errors import SimulationError
from real2sim.sim.raycast import cast_camera
from real2sim.sim.render import overlay_labels, render_camera, render_scene_preview, write_preview
from real2sim.sim.write import load_model
from real2sim.types import CameraIntrinsics

from sim_scenes import assemble_scene, example_scene


def _render(tmp_path, offscreen, intrinsics=None):
    table, objects, default_intrinsics, cam = example_scene()
    intrinsics = intrinsics or default_intrinsics
    xml = assemble_scene(table, objects, intrinsics, cam, SceneConfig(), tmp_path)
    model = load_model(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with offscreen():
        rgb, depth = render_camera(model, data, "input_camera", intrinsics.width,
                                   intrinsics.height)
    return xml, rgb, depth


def test_depth_matches_known_distances(tmp_path, offscreen):
    _, rgb, depth = _render(tmp_path, offscreen)
    assert rgb.shape == (240, 320, 3) and rgb.dtype == np.uint8
    assert depth.shape == (240, 320) and depth.dtype == np.float32
    # Centre pixel sees the table top 0.6 m below the camera.
    assert depth[120, 160] == pytest.approx(0.6, abs=0.01)
    # object_00 (6 cm cube at x = -0.1): its top face is 0.54 m away, at u = cx + fx * x / z.
    u = int(round(159.5 + 300.0 * -0.1 / 0.54))
    assert depth[120, u] == pytest.approx(0.54, abs=0.005)
    # Red box, green box: the colour image shows the visual meshes with their rgba.
    red = rgb[120, u].astype(int)
    assert red[0] > red[1] + 40 and red[0] > red[2] + 40
    green = rgb[120, int(round(159.5 + 300.0 * 0.1 / 0.56))].astype(int)
    assert green[1] > green[0] + 40 and green[1] > green[2] + 40


def test_off_centre_principal_point_and_unequal_focal(tmp_path, offscreen):
    intrinsics = CameraIntrinsics(fx=280.0, fy=320.0, cx=140.0, cy=131.0, width=320, height=240)
    _, _, depth = _render(tmp_path, offscreen, intrinsics)
    # The top face of object_00 (depth 0.54 m) is a rectangle centred on its projection;
    # look only left of the image centre (the cylinder's side also passes 0.54 m).
    v_idx, u_idx = np.nonzero(np.abs(depth[:, :120] - 0.54) < 0.002)
    assert len(u_idx) > 50
    expected_u = intrinsics.cx + intrinsics.fx * -0.1 / 0.54
    expected_v = intrinsics.cy + intrinsics.fy * 0.0 / 0.54
    assert u_idx.mean() == pytest.approx(expected_u, abs=1.0)
    assert v_idx.mean() == pytest.approx(expected_v, abs=1.0)
    width_px = u_idx.max() - u_idx.min() + 1
    height_px = v_idx.max() - v_idx.min() + 1
    assert width_px == pytest.approx(intrinsics.fx * 0.06 / 0.54, abs=1.5)
    assert height_px == pytest.approx(intrinsics.fy * 0.06 / 0.54, abs=1.5)


def test_collision_group_is_hidden(tmp_path, offscreen):
    table, objects, intrinsics, cam = example_scene()
    # Visual mesh smaller than its collision hull: the render must show the visual one.
    small = dataclasses.replace(objects[0].geometry,
                                visual=objects[0].geometry.visual.copy().apply_scale(0.5))
    objects[0] = dataclasses.replace(objects[0], geometry=small)
    xml = assemble_scene(table, objects, intrinsics, cam, SceneConfig(), tmp_path)
    model = load_model(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with offscreen():
        _, depth = render_camera(model, data, "input_camera", 320, 240)
    # The half-size visual cube (3 cm, centred at 3 cm) has its top 0.555 m away.
    u = int(round(159.5 + 300.0 * -0.1 / 0.555))
    assert depth[120, u] == pytest.approx(0.555, abs=0.003)


def test_unknown_camera_raises(tmp_path, offscreen):
    xml, _, _ = _render(tmp_path, offscreen)
    model = load_model(xml)
    with pytest.raises(SimulationError, match="input_camera"):
        render_camera(model, mujoco.MjData(model), "no_such_camera", 32, 24)


def test_preview_png_layout(tmp_path, offscreen):
    xml, rgb, _ = _render(tmp_path, offscreen)
    labels = np.zeros((240, 320), np.int32)
    labels[100:140, 40:80] = 1
    labels[0:5, :] = -1
    path = render_scene_preview(xml, rgb, labels, tmp_path / "preview.png")
    image = np.asarray(Image.open(path))
    assert image.shape == (240, 960, 3)
    np.testing.assert_array_equal(image[:, :320], rgb)  # left: the photo itself
    assert not np.array_equal(image[110, 320 + 50], rgb[110, 50])  # middle: tinted object
    np.testing.assert_array_equal(image[200, 320 + 200], rgb[200, 200])  # table untouched
    # Right: the scene ray-cast from input_camera (sim/raycast.py), as the build shows it.
    model = load_model(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cast, _ = cast_camera(model, data, "input_camera", 320, 240, depth=False)
    np.testing.assert_array_equal(image[:, 640:], cast)
    # Same inputs, same bytes.
    again = write_preview(rgb, labels, image[:, 640:], tmp_path / "again.png")
    assert np.array_equal(np.asarray(Image.open(again)), image)


def test_overlay_palette_is_deterministic_and_checks_shape(tmp_path):
    color = np.full((4, 4, 3), 100, np.uint8)
    labels = np.array([[0, 1, 2, 3]] * 4)
    first, second = overlay_labels(color, labels), overlay_labels(color, labels)
    np.testing.assert_array_equal(first, second)
    assert len({tuple(first[0, i]) for i in range(4)}) == 4
    with pytest.raises(SimulationError, match="differ in size"):
        overlay_labels(color, labels[:2])
    # Labels cycle through the palette: object 9 gets object 1's colour.
    np.testing.assert_array_equal(overlay_labels(color, np.full((4, 4), 9))[0, 0], first[0, 1])
    small = write_preview(color, labels, np.zeros((2, 2, 3), np.uint8), tmp_path / "p.png")
    assert Image.open(small).size == (12, 4)


def test_only_unavailable_offscreen_rendering_skips(tmp_path, offscreen, monkeypatch):
    # The message render.py raises when no GL context can be made is the one skip reason ...
    def no_gl(*args, **kwargs):
        raise RuntimeError("gladLoadGL error")

    monkeypatch.setattr(mujoco, "Renderer", no_gl)
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><camera name='c'/></worldbody>"
                                           "</mujoco>")
    with pytest.raises(pytest.skip.Exception, match="offscreen rendering is unavailable"):
        with offscreen():
            render_camera(model, mujoco.MjData(model), "c", 32, 24)
    # ... every other SimulationError fails the test (a skip here would hide it).
    try:
        with pytest.raises(SimulationError, match="no_such_camera"):
            with offscreen():
                render_camera(model, mujoco.MjData(model), "no_such_camera", 32, 24)
    except pytest.skip.Exception:
        pytest.fail("offscreen() skipped on an error that is not about offscreen rendering")
