"""cast_camera: MuJoCo ray casting reproduces the photo geometry and OpenGL's depth, no GL."""
from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from real2sim.config import SceneConfig
from real2sim.errors import SimulationError
from real2sim.sim.raycast import cast_camera
from real2sim.sim.render import render_camera
from real2sim.sim.write import load_model
from real2sim.types import CameraIntrinsics

from sim_scenes import assemble_scene, example_scene


def _scene(tmp_path, intrinsics=None, objects=None):
    table, default_objects, default_intrinsics, cam = example_scene()
    xml = assemble_scene(table, objects or default_objects, intrinsics or default_intrinsics,
                         cam, SceneConfig(), tmp_path)
    model = load_model(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def test_depth_and_colour_of_known_geometry(tmp_path):
    model, data = _scene(tmp_path)
    rgb, depth = cast_camera(model, data, "input_camera", 320, 240)
    assert rgb.shape == (240, 320, 3) and rgb.dtype == np.uint8
    assert depth.shape == (240, 320) and depth.dtype == np.float32
    assert depth[120, 160] == pytest.approx(0.6, abs=1e-4)  # the table top, straight below
    u = int(round(159.5 + 300.0 * -0.1 / 0.54))  # object_00's top face, 0.54 m away
    assert depth[120, u] == pytest.approx(0.54, abs=1e-4)
    red = rgb[120, u].astype(int)
    assert red[0] > red[1] + 40 and red[0] > red[2] + 40
    green = rgb[120, int(round(159.5 + 300.0 * 0.1 / 0.56))].astype(int)
    assert green[1] > green[0] + 40 and green[1] > green[2] + 40


@pytest.mark.parametrize("intrinsics, size", [
    (None, (320, 240)),
    (CameraIntrinsics(fx=280.0, fy=320.0, cx=140.0, cy=131.0, width=320, height=240), (320, 240)),
    (CameraIntrinsics(fx=280.0, fy=320.0, cx=140.0, cy=131.0, width=320, height=240), (160, 120)),
])
def test_depth_is_openGLs(tmp_path, offscreen, intrinsics, size):
    # Off-centre principal point, unequal focal lengths and a size other than the camera's:
    # the rays follow MuJoCo's own camera model, so the depth is the renderer's.
    model, data = _scene(tmp_path, intrinsics)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    with offscreen():
        _, depth_gl = render_camera(model, data, "input_camera", *size, color=False,
                                    hidden_in_depth=(floor,))
    _, depth = cast_camera(model, data, "input_camera", *size, color=False,
                           hidden_in_depth=(floor,))
    far = model.vis.map.zfar * model.stat.extent
    seen, seen_gl = depth < 0.999 * far, depth_gl < 0.999 * far
    # Pixels on a silhouette may fall either side of it (rasterisation against pixel centres).
    assert (seen != seen_gl).mean() < 1e-3
    assert (np.abs(depth - depth_gl)[seen & seen_gl] < 1e-4).mean() > 0.995


def test_fovy_camera_without_intrinsics(tmp_path, offscreen):
    model, data = _scene(tmp_path)
    model.cam_sensorsize[:] = 0  # a camera given by fovy alone
    with offscreen():
        _, depth_gl = render_camera(model, data, "input_camera", 320, 240, color=False)
    _, depth = cast_camera(model, data, "input_camera", 320, 240, color=False)
    assert np.abs(depth - depth_gl)[120, 40:280].max() < 1e-4


def test_collision_hulls_are_not_seen(tmp_path):
    table, objects, _, _ = example_scene()
    # Visual mesh smaller than its collision hull: the rays must see the visual one.
    small = dataclasses.replace(objects[0].geometry,
                                visual=objects[0].geometry.visual.copy().apply_scale(0.5))
    objects[0] = dataclasses.replace(objects[0], geometry=small)
    model, data = _scene(tmp_path, objects=objects)
    _, depth = cast_camera(model, data, "input_camera", 320, 240, color=False)
    u = int(round(159.5 + 300.0 * -0.1 / 0.555))  # the half-size cube's top, 0.555 m away
    assert depth[120, u] == pytest.approx(0.555, abs=1e-3)


def test_hidden_geoms_are_seen_through_in_depth_only(tmp_path):
    model, data = _scene(tmp_path)
    u = int(round(159.5 + 300.0 * -0.1 / 0.54))
    hit = np.array([-1], np.int32)
    origin = data.cam_xpos[0]
    ray = data.cam_xmat[0].reshape(3, 3) @ np.array([(u - 159.5) / 300.0, 0.0, -1.0])
    mujoco.mj_ray(model, data, origin, ray, np.array([1, 0, 1, 0, 0, 0], np.uint8), 1, -1, hit)
    cube = int(hit[0])
    assert model.geom_bodyid[cube] > 0  # the ray at u meets object_00's visual mesh
    groups = model.geom_group.copy()
    rgb, depth = cast_camera(model, data, "input_camera", 320, 240, hidden_in_depth=(cube,))
    assert depth[120, u] == pytest.approx(0.6, abs=1e-4)  # the table under the cube
    red = rgb[120, u].astype(int)
    assert red[0] > red[1] + 40  # the colour still shows the cube
    np.testing.assert_array_equal(model.geom_group, groups)  # groups restored


def test_unknown_camera_raises(tmp_path):
    model, data = _scene(tmp_path)
    with pytest.raises(SimulationError, match="input_camera"):
        cast_camera(model, data, "no_such_camera", 32, 24)
