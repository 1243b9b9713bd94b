"""A robot in the scene (sim/robot.py, sim/robot_scene.py): attach, names, pose, keyframe hold,
collisions, copied assets, options, bad files; and check_stability's default options."""
from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest

from real2sim.config import ValidationConfig
from real2sim.errors import ConfigError, InputFileError
from real2sim.sim.robot import RobotHold, RobotRequest, default_robot_pose_table, parse_robot_pose
from real2sim.sim.robot_scene import add_robot, attach_robot_to_scene_dir, robot_collisions
from real2sim.sim.stability import check_stability, default_options_check
from robot_arm import write_arm, write_scene_folder

EXTENT = (-0.3, 0.3, -0.3, 0.3)
OBJECTS_CENTRE = np.array([0.0, 0.1 / 3, 0.0])


def camera_at(x: float, y: float, z: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = [x, y, z]
    return pose


@pytest.fixture
def scene_xml(tmp_path) -> Path:
    return write_scene_folder(tmp_path / "scene")


def attach(scene_xml: Path, out: Path, robot: Path, pose=None, keyframe=None, cfg=None):
    return add_robot(scene_xml, RobotRequest(robot, pose, keyframe), out, EXTENT,
                     camera_at(0.0, 0.0, 0.6), np.eye(4), OBJECTS_CENTRE,
                     cfg or ValidationConfig())


def test_parse_robot_pose():
    assert parse_robot_pose("-0.4, 0, 0.01, 90") == (-0.4, 0.0, 0.01, 90.0)
    for bad in ("1,2,3", "a,b,c,d", "0,0,0,nan"):
        with pytest.raises(ConfigError, match="x,y,z,yaw"):
            parse_robot_pose(bad)


def test_default_pose_is_at_the_edge_nearest_the_camera_facing_the_objects():
    # Camera beyond the +x edge: the robot stands on that edge and looks back along -x.
    x, y, z, yaw = default_robot_pose_table(EXTENT, camera_at(0.9, 0.0, 0.5),
                                            np.array([0.0, 0.1, 0.0]))
    assert (x, y, z) == (0.3, 0.1, 0.0)
    assert yaw == pytest.approx(180.0)
    # Camera above the table, nearer the -y edge: that edge, turned towards the target.
    x, y, _, yaw = default_robot_pose_table(EXTENT, camera_at(0.05, -0.2, 0.6),
                                            np.array([0.1, 0.1, 0.0]))
    assert (x, y) == (0.1, -0.3)
    assert yaw == pytest.approx(90.0)


def test_robot_at_the_default_pose_clashes_with_nothing_and_is_prefixed(scene_xml, tmp_path):
    result = attach(scene_xml, tmp_path / "out", write_arm(tmp_path / "robot"))
    record = result.record
    assert record["pose_source"] == "default" and record["keyframe"] == "home"
    assert record["pose_table"] == {"x": -0.3, "y": pytest.approx(0.1 / 3), "z": 0.0,
                                    "yaw_deg": pytest.approx(0.0)}
    assert record["collisions"] == []
    assert result.stability.passed, result.stability
    assert sorted(result.stability.translation_m) == ["object_00", "object_01", "object_02"]
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "scene.xml"))
    robot_names = [model.body(b).name for b in range(model.nbody)
                   if model.body(b).name not in ("world", "object_00", "object_01", "object_02")]
    assert robot_names == ["robot/base", "robot/link1", "robot/link2", "robot/gripper"]
    assert [model.actuator(i).name for i in range(model.nu)] == [
        "robot/yaw_act", "robot/shoulder_act", "robot/elbow_act"]
    assert [model.key(i).name for i in range(model.nkey)] == ["robot/home", "robot/reach"]
    assert model.geom("table_collision").id >= 0 and model.geom("robot/gripper_geom").id >= 0


def test_robot_placed_into_an_object_reports_the_collision(scene_xml, tmp_path):
    result = attach(scene_xml, tmp_path / "out", write_arm(tmp_path / "robot"),
                    pose=(-0.1, 0.0, 0.0, 0.0))
    hits = {(c["robot_geom"], c["object"]): c for c in result.record["collisions"]}
    assert ("robot/base_geom", "object_00") in hits, hits
    # The base (6 cm tall, radius 5 cm) stands in the middle of the 6 cm cube.
    assert hits[("robot/base_geom", "object_00")]["penetration_m"] > 0.02
    assert not result.stability.passed


def test_keyframe_is_held_during_validation(tmp_path):
    # A 3 cm cube lies on the gripper of a limp arm (no actuators) stretched out at keyframe
    # `reach`, base at x = -0.25: the gripper's top face is at z = 0.18, x in [-0.04, 0.0].
    # Held, the cube stays; let go, the arm falls and the cube drops to the table.
    import trimesh
    from sim_scenes import object_from_mesh

    pose = np.eye(4)
    pose[:3, 3] = [-0.02, 0.0, 0.18 + 0.015]
    cube = object_from_mesh("object_03", trimesh.creation.box((0.03, 0.03, 0.03)), pose, 500.0,
                            (0.9, 0.9, 0.2, 1.0))
    scene_xml = write_scene_folder(tmp_path / "scene", extra_objects=(cube,))
    arm = write_arm(tmp_path / "robot", actuated=False)
    result = attach(scene_xml, tmp_path / "out", arm, pose=(-0.25, 0.0, 0.0, 0.0),
                    keyframe="reach")
    assert result.stability.passed, result.stability.translation_m
    let_go = check_stability(tmp_path / "out" / "scene.xml", ValidationConfig())
    assert not let_go.passed and let_go.translation_m["object_03"] > 0.05, let_go.translation_m


def test_hold_puts_every_robot_joint_back_at_the_keyframe(scene_xml, tmp_path):
    attach(scene_xml, tmp_path / "out", write_arm(tmp_path / "robot", actuated=False),
           keyframe="home")
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "scene.xml"))
    data = mujoco.MjData(model)
    held = RobotHold("robot/", "robot/home").bind(model)
    for _ in range(200):
        held.apply(data)
        mujoco.mj_step(model, data)
    held.apply(data)
    joints = [model.joint(f"robot/{n}").qposadr[0] for n in ("yaw", "shoulder", "elbow")]
    np.testing.assert_allclose(data.qpos[joints], [0.0, -0.5, 1.0])
    assert {model.body(b).name for b in held.body_ids} == {
        "robot/base", "robot/link1", "robot/link2", "robot/gripper"}


def test_robot_options_are_replaced_and_recorded_without_a_mujoco_log(scene_xml, tmp_path,
                                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = attach(scene_xml, tmp_path / "out", write_arm(tmp_path / "robot"))
    assert result.record["dropped_options"] == {
        "integrator": {"robot": "mjINT_RK4", "scene": "mjINT_IMPLICITFAST"},
        "timestep": {"robot": 0.001, "scene": 0.002}}
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "scene.xml"))
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.impratio == 10.0
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_robot_meshes_and_textures_travel_with_the_scene(scene_xml, tmp_path):
    import trimesh
    from PIL import Image

    robot_dir = tmp_path / "mesh_robot"
    (robot_dir / "assets").mkdir(parents=True)
    trimesh.creation.box((0.1, 0.1, 0.04)).export(robot_dir / "assets" / "base.obj")
    Image.new("RGB", (4, 4), (200, 30, 30)).save(robot_dir / "assets" / "red.png")
    (robot_dir / "robot.xml").write_text(
        '<mujoco><compiler meshdir="assets" texturedir="assets"/><asset>'
        '<mesh name="base" file="base.obj"/><texture name="red" type="2d" file="red.png"/>'
        '<material name="red" texture="red"/></asset><worldbody><body name="base">'
        '<geom type="mesh" mesh="base" material="red"/></body></worldbody></mujoco>')
    attach(scene_xml, tmp_path / "out", robot_dir / "robot.xml", pose=(0.25, 0.25, 0.0, 0.0))
    assert (tmp_path / "out" / "meshes" / "robot" / "assets" / "base.obj").is_file()
    assert (tmp_path / "out" / "meshes" / "robot" / "assets" / "red.png").is_file()
    moved = shutil.copytree(tmp_path / "out", tmp_path / "elsewhere" / "scene")
    shutil.rmtree(robot_dir)  # the scene folder needs nothing of the robot's folder
    model = mujoco.MjModel.from_xml_path(str(moved / "scene.xml"))
    assert model.mesh("robot/base").id >= 0 and model.ntex == 1


def test_bad_robot_files_raise_one_clear_error(scene_xml, tmp_path):
    with pytest.raises(InputFileError, match="does not exist"):
        attach(scene_xml, tmp_path / "out", tmp_path / "missing.xml")
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body><geom type='box'/></worldbody></mujoco>")
    with pytest.raises(InputFileError, match="could not compile") as caught:
        attach(scene_xml, tmp_path / "out", broken)
    assert "broken.xml" in str(caught.value) and "\n" not in str(caught.value)
    with pytest.raises(ConfigError, match="home, reach"):
        attach(scene_xml, tmp_path / "out", write_arm(tmp_path / "robot"), keyframe="wave")


def test_attach_to_a_scene_folder_updates_scene_json(scene_xml, tmp_path):
    cfg = ValidationConfig()
    scene = attach_robot_to_scene_dir(scene_xml.parent, RobotRequest(write_arm(tmp_path / "r")),
                                      tmp_path / "with_robot", cfg)
    written = json.loads((tmp_path / "with_robot" / "scene.json").read_text())
    assert written["robot"]["file"] == scene["robot"]["file"] == "arm.xml"
    assert written["validation"]["passed"] and written["validation"]["default_options"]["passed"]
    assert written["objects"][0]["stability"]["translation_m"] < 0.01
    with pytest.raises(InputFileError, match="already has a robot"):
        attach_robot_to_scene_dir(tmp_path / "with_robot", RobotRequest(write_arm(tmp_path / "r")),
                                  tmp_path / "twice", cfg)
    with pytest.raises(InputFileError, match="not a scene folder"):
        attach_robot_to_scene_dir(tmp_path, RobotRequest(write_arm(tmp_path / "r")),
                                  tmp_path / "none", cfg)


def test_collisions_name_static_geoms_and_unnamed_robot_geoms(scene_xml, tmp_path):
    robot = tmp_path / "stick.xml"  # an unnamed geom poking 2 cm into the table top
    robot.write_text('<mujoco><worldbody><body name="stick"><joint axis="0 0 1"/>'
                     '<geom type="box" size="0.02 0.02 0.05" pos="0 0 0.03"/></body>'
                     '</worldbody></mujoco>')
    result = attach(scene_xml, tmp_path / "out", robot, pose=(0.2, -0.2, 0.0, 0.0))
    hit, = result.record["collisions"]
    assert hit["robot_geom"] == "robot/stick geom 0" and hit["object"] == "table_collision"
    assert hit["penetration_m"] == pytest.approx(0.02, abs=1e-4)
    assert robot_collisions(tmp_path / "out" / "scene.xml", RobotHold("robot/", None)) == \
        result.record["collisions"]


def test_default_options_replace_the_files_own(tmp_path):
    # A box floating with gravity disabled by the file: it stands only with its own options.
    xml = tmp_path / "floating.xml"
    xml.write_text('<mujoco><option impratio="10" cone="elliptic"><flag gravity="disable"/>'
                   '</option><worldbody><body name="object_00" pos="0 0 0.5"><freejoint/>'
                   '<geom type="box" size="0.02 0.02 0.02"/></body></worldbody></mujoco>')
    cfg = ValidationConfig()
    assert check_stability(xml, cfg).passed
    assert not check_stability(xml, cfg, options="default").passed
    record = default_options_check(xml, cfg)
    assert not record["passed"] and record["max_translation_m"] > 0.5
    with pytest.raises(ConfigError, match="scene, default"):
        check_stability(xml, cfg, options="mine")


def test_fixed_scene_stands_under_mujoco_default_options(scene_xml):
    record = default_options_check(scene_xml, dataclasses.replace(ValidationConfig()))
    assert record["passed"] and record["max_translation_m"] < 0.001, record
    assert math.isfinite(record["max_rotation_deg"])


def test_unnamed_robot_bodies_and_keyframes_get_names(scene_xml, tmp_path):
    robot = tmp_path / "pendulum.xml"
    robot.write_text('<mujoco><worldbody><body pos="0 0 0.3"><joint axis="0 1 0"/><geom '
                     'type="box" size="0.01 0.01 0.05"/></body></worldbody><keyframe>'
                     '<key qpos="0.3"/></keyframe></mujoco>')
    result = attach(scene_xml, tmp_path / "out", robot, pose=(0.2, -0.2, 0.0, 0.0))
    assert result.record["keyframe"] == "key_00" and result.stability.passed
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "scene.xml"))
    assert model.body("robot/root_00").id > 0 and model.key("robot/key_00").qpos[-1] == 0.3


def test_a_robot_with_a_free_base_is_held_and_not_measured(scene_xml, tmp_path):
    robot = tmp_path / "drone.xml"  # floats 0.5 m above the table only while held
    robot.write_text('<mujoco><worldbody><body name="hull" pos="0 0 0.5"><freejoint/>'
                     '<geom type="box" size="0.05 0.05 0.02"/></body></worldbody></mujoco>')
    result = attach(scene_xml, tmp_path / "out", robot, pose=(0.2, -0.2, 0.0, 0.0))
    assert result.stability.passed and "robot/hull" not in result.stability.translation_m
    let_go = check_stability(tmp_path / "out" / "scene.xml", ValidationConfig())
    assert not let_go.passed and let_go.translation_m["robot/hull"] > 0.4
