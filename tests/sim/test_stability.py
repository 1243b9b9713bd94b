"""Settle test in the mujoco_menagerie style: fixed duration, any MuJoCo warning fails, drift
is checked; and the --settle helper."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from real2sim.config import SceneConfig, ValidationConfig
from real2sim.errors import SimulationError
from real2sim.sim.stability import apply_settled_poses, check_stability
from real2sim.types import StabilityReport

from sim_scenes import assemble_scene, example_scene, object_from_mesh

CFG = ValidationConfig(seconds=1.0)


def _write(tmp_path, objects=None, scene_from_table=None):
    table, default_objects, intrinsics, cam = example_scene()
    return assemble_scene(table, default_objects if objects is None else objects, intrinsics,
                          cam, SceneConfig(), tmp_path, scene_from_table=scene_from_table)


def test_resting_scene_passes(tmp_path):
    report = check_stability(_write(tmp_path), CFG)
    assert report.passed, report
    assert report.seconds == pytest.approx(1.0)
    assert sorted(report.translation_m) == ["object_00", "object_01", "object_02"]
    assert max(report.translation_m.values()) < 1e-3
    assert max(report.rotation_deg.values()) < 0.5
    assert report.warnings == [] and not report.has_nan
    assert report.max_penetration_m < SceneConfig().overlap_tolerance_m
    pos, quat = report.settled_poses["object_00"]
    assert pos[2] == pytest.approx(0.03, abs=1e-3) and len(quat) == 4


def test_object_in_mid_air_fails_on_drift(tmp_path):
    table, objects, _, _ = example_scene()
    lifted = objects[1].table_from_body.copy()
    lifted[2, 3] += 0.2
    objects[1] = dataclasses.replace(objects[1], table_from_body=lifted)
    report = check_stability(_write(tmp_path, objects), CFG)
    assert not report.passed
    assert report.translation_m["object_01"] > 0.15
    assert report.translation_m["object_00"] < CFG.max_translation_m
    assert report.warnings == []


def test_warning_fails_the_check(tmp_path):
    # A hinge with an absurd spring: MuJoCo flags the huge acceleration (mjWARN_BADQACC).
    xml = tmp_path / "unstable.xml"
    xml.write_text('<mujoco><worldbody><body name="arm">'
                   '<joint type="hinge" stiffness="1e14" springref="1"/>'
                   '<geom type="capsule" size="0.02" fromto="0 0 0 0.3 0 0" mass="1"/>'
                   '</body></worldbody></mujoco>')
    report = check_stability(xml, CFG)
    assert not report.passed
    assert any(w.startswith("mjWARN_BADQACC") for w in report.warnings)
    assert report.seconds < CFG.seconds  # stopped at the first warning


def test_any_mjcf_without_free_bodies(tmp_path):
    xml = tmp_path / "static.xml"
    xml.write_text('<mujoco><worldbody><geom type="plane" size="1 1 0.1"/>'
                   '<body name="lamp" pos="0 0 1"><geom type="sphere" size="0.1"/></body>'
                   '</worldbody></mujoco>')
    report = check_stability(xml, ValidationConfig(seconds=0.1))
    assert report.passed and report.translation_m == {} and report.settled_poses == {}


def test_unloadable_file_raises(tmp_path):
    xml = tmp_path / "scene.xml"
    xml.write_text("<mujoco><worldbody><body><geom type='mesh' mesh='missing'/></body>"
                   "</worldbody></mujoco>")
    with pytest.raises(SimulationError, match="missing"):
        check_stability(xml, CFG)


def test_apply_settled_poses_drops_objects_to_rest(tmp_path):
    table, objects, _, _ = example_scene()
    robot_from_table = np.eye(4)
    robot_from_table[:3, 3] = [0.4, 0.1, 0.75]
    raised = objects[0].table_from_body.copy()
    raised[2, 3] += 0.004  # 4 mm above the table: falls, passes, but not at rest
    objects[0] = dataclasses.replace(objects[0], table_from_body=raised)
    first = check_stability(_write(tmp_path / "a", objects, robot_from_table), CFG)
    assert first.translation_m["object_00"] > 0.003
    settled = apply_settled_poses(objects, first, robot_from_table)
    assert settled[0].table_from_body[2, 3] == pytest.approx(0.03, abs=1e-3)  # table frame
    second = check_stability(_write(tmp_path / "b", settled, robot_from_table), CFG)
    assert second.passed and second.translation_m["object_00"] < 1e-3
    assert objects[0].table_from_body[2, 3] == pytest.approx(0.034)  # input untouched


def test_apply_settled_poses_rejects_nan():
    _, objects, _, _ = example_scene()
    bad = StabilityReport(False, 1.0, {}, {}, 0.0, [], True,
                          {"object_00": ([float("nan")] * 3, [1.0, 0.0, 0.0, 0.0])})
    with pytest.raises(SimulationError, match="NaN"):
        apply_settled_poses(objects, bad)


def test_scanned_ycb_box_settles(tmp_path, shared_data_dir):
    import trimesh

    mesh = trimesh.load(shared_data_dir / "meshes" / "003_cracker_box.obj", force="mesh")
    mesh.apply_translation(-mesh.bounds.mean(axis=0))  # body frame at the box centre
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.05, -mesh.bounds[0, 2] - 0.002]  # sunk 2 mm: overlap lifts it
    table, objects, intrinsics, cam = example_scene()
    scan = object_from_mesh("object_03", mesh, pose, 300.0, (0.9, 0.7, 0.2, 1.0))
    xml = assemble_scene(table, objects[:2] + [scan], intrinsics, cam, SceneConfig(), tmp_path)
    report = check_stability(xml, CFG)
    assert report.passed, report
    assert report.translation_m["object_03"] < 2e-3
