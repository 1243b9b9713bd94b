"""build_spec: compiles, follows the visual/collision class conventions, places the camera."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from real2sim.config import SceneConfig
from real2sim.errors import ConfigError, GeometryError, SimulationError
from real2sim.sim.spec import MJCAM_FROM_CVCAM, build_spec, compile_spec, format_obj

from sim_scenes import example_scene, object_from_mesh


def translation(x: float, y: float, z: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = [x, y, z]
    return pose


def make_scene():
    table, objects, _, cam = example_scene()
    return table, objects, cam


INTRINSICS = example_scene()[2]


def test_spec_compiles_with_conventions():
    table, objects, cam = make_scene()
    model = compile_spec(build_spec(table, objects, INTRINSICS, cam, SceneConfig()))
    for obj in objects:
        visual = model.geom(f"{obj.name}_visual")
        assert visual.group[0] == 2 and visual.contype[0] == 0 and visual.conaffinity[0] == 0
        collision = model.geom(f"{obj.name}_collision_00")
        assert collision.group[0] == 3 and collision.contype[0] == 1
        assert collision.friction[0] == pytest.approx(SceneConfig().friction)
        assert model.mesh(f"{obj.name}_visual").id >= 0
        body = model.body(obj.name)
        assert model.jnt_type[body.jntadr[0]] == mujoco.mjtJoint.mjJNT_FREE
        np.testing.assert_allclose(model.body_pos[body.id], obj.table_from_body[:3, 3])
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.opt.impratio == pytest.approx(10.0)
    assert model.geom("table_collision").type[0] == mujoco.mjtGeom.mjGEOM_BOX


def test_visual_geoms_add_no_mass():
    table, objects, cam = make_scene()
    model = compile_spec(build_spec(table, objects, INTRINSICS, cam, SceneConfig()))
    expected = sum(obj.geometry.mass.mass for obj in objects)
    assert model.body_mass.sum() == pytest.approx(expected, rel=1e-9)
    for obj in objects:
        assert model.body(obj.name).mass[0] == pytest.approx(obj.geometry.mass.mass)
        # Principal moments are preserved (MuJoCo diagonalises the full inertia).
        np.testing.assert_allclose(np.sort(model.body(obj.name).inertia),
                                   np.sort(np.linalg.eigvalsh(obj.geometry.mass.inertia)),
                                   rtol=1e-6)


def test_table_top_at_zero_and_covers_extent():
    table, objects, cam = make_scene()
    model = compile_spec(build_spec(table, objects, INTRINSICS, cam, SceneConfig()))
    geom = model.geom("table_collision")
    top = model.geom_pos[geom.id][2] + model.geom_size[geom.id][2]
    assert top == pytest.approx(0.0, abs=1e-9)
    assert model.geom_size[geom.id][2] * 2 == pytest.approx(SceneConfig().table_thickness_m)
    assert model.geom_size[geom.id][0] > 0.3 and model.geom_size[geom.id][1] > 0.3
    assert model.geom("floor").pos[2] < -0.5


def test_input_camera_pose_is_opencv_rotated():
    table, objects, cam = make_scene()
    model = compile_spec(build_spec(table, objects, INTRINSICS, cam, SceneConfig()))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam_id = model.camera("input_camera").id
    np.testing.assert_allclose(data.cam_xpos[cam_id], cam[:3, 3], atol=1e-9)
    np.testing.assert_allclose(data.cam_xmat[cam_id].reshape(3, 3), cam[:3, :3] @ MJCAM_FROM_CVCAM,
                               atol=1e-9)
    assert model.vis.global_.offwidth >= INTRINSICS.width
    assert model.vis.global_.offheight >= INTRINSICS.height


def test_scene_from_table_moves_everything():
    table, objects, cam = make_scene()
    robot_from_table = translation(0.5, -0.2, 0.8)
    robot_from_table[:3, :3] = trimesh.transformations.rotation_matrix(0.3, [0, 0, 1])[:3, :3]
    model = compile_spec(build_spec(table, objects, INTRINSICS, cam, SceneConfig(),
                                    scene_from_table=robot_from_table))
    expected = robot_from_table @ objects[0].table_from_body
    np.testing.assert_allclose(model.body_pos[model.body("object_00").id], expected[:3, 3],
                               atol=1e-9)
    table_geom = model.geom("table_collision").id
    top_centre = model.geom_pos[table_geom] + robot_from_table[:3, 2] * model.geom_size[table_geom][2]
    assert (np.linalg.inv(robot_from_table) @ [*top_centre, 1.0])[2] == pytest.approx(0, abs=1e-9)


def test_format_obj_is_fixed_and_one_based():
    text = format_obj(np.array([[0.0, -1e-9, 1.0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    assert text == b"v 0.000000 0.000000 1.000000\nv 1.000000 0.000000 0.000000\n" \
                   b"v 0.000000 1.000000 0.000000\nf 1 2 3\n"


def test_bad_inputs_raise_clear_errors():
    table, objects, cam = make_scene()
    with pytest.raises(ConfigError, match="integrator"):
        build_spec(table, objects, INTRINSICS, cam, SceneConfig(integrator="rk5"))
    with pytest.raises(SimulationError, match="not unique"):
        build_spec(table, [objects[0], objects[0]], INTRINSICS, cam, SceneConfig())
    with pytest.raises(GeometryError, match="watertight"):
        open_box = trimesh.creation.box((0.1, 0.1, 0.1))
        open_box = trimesh.Trimesh(open_box.vertices, open_box.faces[:-2])
        object_from_mesh("object_09", open_box, np.eye(4), 500.0, (1, 1, 1, 1))


def test_unusable_table_extent_falls_back_to_a_metre():
    table, objects, cam = make_scene()
    table.extent_table = (float("nan"), 0.0, 0.0, 0.0)
    model = compile_spec(build_spec(table, objects[:1], INTRINSICS, cam, SceneConfig()))
    half = model.geom_size[model.geom("table_collision").id]
    assert half[0] == pytest.approx(0.5 + 0.05) and half[1] == pytest.approx(0.5 + 0.05)


def test_a_flat_bodys_inertia_is_raised_just_enough_for_mujoco():
    from real2sim.sim.spec import physical_inertia

    # A 22 x 11 cm sheet: its moments meet A + B = C; float noise put C above A + B.
    flat = np.diag([0.11 ** 2 / 12, 0.22 ** 2 / 12, (0.11 ** 2 + 0.22 ** 2) / 12 * (1 + 1e-7)])
    fixed = physical_inertia(flat)
    a, b, c = np.linalg.eigvalsh(fixed)
    assert a + b >= c
    assert np.allclose(fixed, flat, rtol=1e-4, atol=0.0)
    box = np.diag([2.0, 3.0, 4.0])  # a solid's inertia is left as it is
    assert physical_inertia(box) is box
