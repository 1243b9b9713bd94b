"""URDF export: yourdfpy loads it, and what it loads agrees with the MJCF."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yourdfpy

from export_checks import (assert_matches_mjcf, assert_pose_close, capsule_gap, mjcf_truth,
                           transform)
from real2sim.export.text import CAPSULE_SEGMENTS
from real2sim.export.urdf import FLOOR_THICKNESS_M
from real2sim.export.writer import export_scene

# yourdfpy's own call into trimesh, not ours
pytestmark = pytest.mark.filterwarnings("ignore:.*Scene.dump.*:DeprecationWarning")


@pytest.fixture(scope="module")
def urdf_dirs(scene_dir, tmp_path_factory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("urdf") / "out"
    export_scene(scene_dir, "urdf", out)
    return scene_dir, out


def _geometry(geometry: yourdfpy.Geometry, origin: np.ndarray, root: Path) -> dict:
    """A URDF geometry as {kind, size (MuJoCo convention), pose, vertices}."""
    if geometry.box is not None:
        return {"kind": "box", "size": np.asarray(geometry.box.size) / 2, "pose": origin,
                "vertices": None}
    if geometry.sphere is not None:
        return {"kind": "sphere", "size": np.array([geometry.sphere.radius, 0, 0]),
                "pose": origin, "vertices": None}
    if geometry.cylinder is not None:
        return {"kind": "cylinder", "size": np.array([geometry.cylinder.radius,
                                                      geometry.cylinder.length / 2, 0]),
                "pose": origin, "vertices": None}
    mesh = trimesh.load(root / geometry.mesh.filename, process=False, force="mesh")
    return {"kind": "mesh", "size": None, "pose": origin, "vertices": transform(origin, mesh.vertices)}


def read_urdf(path: Path) -> tuple[yourdfpy.URDF, dict]:
    """scene.urdf through yourdfpy, in export_checks' description (scene frame)."""
    robot = yourdfpy.URDF.load(str(path), build_collision_scene_graph=True,
                               load_collision_meshes=True)
    joints = {joint.child: joint for joint in robot.robot.joints}
    links = {}
    for link in robot.robot.links:
        if link.name == "world":
            continue
        world_from_link = robot.get_transform(link.name, "world")
        entry = {"fixed": joints[link.name].type == "fixed", "mass": 0.0, "com": np.zeros(3),
                 "inertia": np.zeros((3, 3)), "colliders": {}}
        if link.inertial is not None:
            world_from_inertial = world_from_link @ link.inertial.origin
            rot = world_from_inertial[:3, :3]
            entry.update(mass=link.inertial.mass, com=world_from_inertial[:3, 3],
                         inertia=rot @ link.inertial.inertia @ rot.T)
        for collision in link.collisions:
            shape = _geometry(collision.geometry, world_from_link @ collision.origin, path.parent)
            entry["colliders"][collision.name] = shape
        links[link.name] = entry
    return robot, links


def test_urdf_matches_mjcf(urdf_dirs):
    scene_dir, out = urdf_dirs
    truth = mjcf_truth(scene_dir / "scene.xml")
    robot, exported = read_urdf(out / "scene.urdf")
    assert_matches_mjcf(exported, truth, skip_kinds=("capsule", "plane"))
    # yourdfpy loaded every collision mesh (it joins each link's into one geometry)
    assert len(robot.collision_scene.geometry) == sum(bool(t["colliders"]) for t in truth.values())
    free = [j for j in robot.robot.joints if j.type == "floating"]
    assert sorted(j.child for j in free) == sorted(n for n, t in truth.items() if not t["fixed"])


def test_urdf_capsule_is_its_hull_and_floor_a_box_under_the_plane(urdf_dirs):
    scene_dir, out = urdf_dirs
    truth = mjcf_truth(scene_dir / "scene.xml")
    _, exported = read_urdf(out / "scene.urdf")
    for link, want in truth.items():
        for name, shape in want["colliders"].items():
            got = exported[link]["colliders"][name]
            if shape["kind"] == "capsule":
                assert got["kind"] == "mesh"
                assert capsule_gap(got["vertices"], shape) < 1e-5  # every vertex on the surface
                local = transform(np.linalg.inv(shape["pose"]), got["vertices"])
                height = 2 * (shape["size"][0] + shape["size"][1])
                assert np.ptp(local[:, 2]) == pytest.approx(height, abs=1e-5)
                assert len(local) >= CAPSULE_SEGMENTS * 2
            if shape["kind"] == "plane":
                assert got["kind"] == "box" and got["size"][2] == pytest.approx(FLOOR_THICKNESS_M / 2)
                top = got["pose"][:3, 3] + got["pose"][:3, 2] * got["size"][2]
                np.testing.assert_allclose(top, shape["pose"][:3, 3], atol=1e-9)
                np.testing.assert_allclose(got["pose"][:3, 2], shape["pose"][:3, 2], atol=1e-9)


def test_per_link_files_placed_by_export_json_match_the_scene(urdf_dirs):
    _, out = urdf_dirs
    manifest = json.loads((out / "export.json").read_text())
    _, whole = read_urdf(out / "scene.urdf")
    for entry in manifest["links"]:
        single = yourdfpy.URDF.load(str(out / entry["file"]), load_collision_meshes=True)
        link = single.link_map[entry["name"]]
        world_from_link = np.eye(4)
        w, x, y, z = entry["quat_wxyz"]
        world_from_link[:3, :3] = trimesh.transformations.quaternion_matrix([w, x, y, z])[:3, :3]
        world_from_link[:3, 3] = entry["pos"]
        assert entry["fixed"] == whole[entry["name"]]["fixed"]
        assert entry["colliders"] == len(link.collisions) == len(whole[entry["name"]]["colliders"])
        for collision in link.collisions:
            assert_pose_close(world_from_link @ collision.origin,
                              whole[entry["name"]]["colliders"][collision.name]["pose"],
                              f"{entry['file']}/{collision.name}")


def test_urdf_keeps_friction_for_pybullet(mixed_scene_dir, tmp_path):
    export_scene(mixed_scene_dir, "urdf", tmp_path / "out")
    text = (tmp_path / "out" / "object_03.urdf").read_text()
    assert '<lateral_friction value="0.55" />' in text  # object_03's own friction
    assert '<lateral_friction value="0.8" />' in (tmp_path / "out" / "object_00.urdf").read_text()


def test_pybullet_loads_every_link_where_installed(urdf_dirs):
    pybullet = pytest.importorskip("pybullet")
    _, out = urdf_dirs
    manifest = json.loads((out / "export.json").read_text())
    client = pybullet.connect(pybullet.DIRECT)
    try:
        for entry in manifest["links"]:
            w, x, y, z = entry["quat_wxyz"]
            body = pybullet.loadURDF(str(out / entry["file"]), entry["pos"], [x, y, z, w],
                                     useFixedBase=entry["fixed"], physicsClientId=client)
            mass = pybullet.getDynamicsInfo(body, -1, physicsClientId=client)[0]
            assert mass == pytest.approx(entry["mass_kg"], rel=1e-6, abs=0 if entry["mass_kg"] else 1.0)
    finally:
        pybullet.disconnect(client)
