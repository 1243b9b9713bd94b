"""SDF export: the world file read back (its own pose convention applied here) agrees with the
MJCF: one model per link, same poses, inertials and shapes."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh

from export_checks import assert_matches_mjcf, mjcf_truth, pose_matrix, rpy_matrix, transform
from real2sim.export.writer import export_scene


@pytest.fixture(scope="module")
def sdf_dirs(scene_dir, tmp_path_factory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("sdf") / "out"
    export_scene(scene_dir, "sdf", out)
    return scene_dir, out


def _pose(element: ET.Element) -> np.ndarray:
    values = [float(v) for v in element.find("pose").text.split()]
    return pose_matrix(values[:3], rpy_matrix(*values[3:]))


def _floats(element: ET.Element, tag: str) -> np.ndarray:
    return np.array([float(v) for v in element.find(tag).text.split()])


def _shape(collision: ET.Element, world_from_link: np.ndarray, root: Path) -> dict:
    pose = world_from_link @ _pose(collision)
    geometry = collision.find("geometry")[0]
    kind, size, vertices = geometry.tag, np.zeros(3), None
    if kind == "box":
        size = _floats(geometry, "size") / 2
    elif kind == "sphere":
        size[0] = float(geometry.find("radius").text)
    elif kind in ("cylinder", "capsule"):
        size[:2] = float(geometry.find("radius").text), float(geometry.find("length").text) / 2
    elif kind == "plane":
        assert geometry.find("normal").text == "0 0 1"
    elif kind == "mesh":
        mesh = trimesh.load(root / geometry.find("uri").text, process=False, force="mesh")
        vertices = transform(pose, mesh.vertices)
    return {"kind": kind, "size": size, "pose": pose, "vertices": vertices}


def read_sdf(path: Path) -> dict:
    world = ET.parse(path).getroot().find("world")
    links = {}
    for model in world.findall("model"):
        (link,) = model.findall("link")
        assert link.get("name") == model.get("name")
        world_from_link = _pose(model)
        entry = {"fixed": model.find("static").text == "true", "mass": 0.0, "com": np.zeros(3),
                 "inertia": np.zeros((3, 3)), "colliders": {}}
        inertial = link.find("inertial")
        if inertial is not None:
            world_from_inertial = world_from_link @ _pose(inertial)
            tensor = inertial.find("inertia")
            value = {key: float(tensor.find(key).text) for key in
                     ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
            local = np.array([[value["ixx"], value["ixy"], value["ixz"]],
                              [value["ixy"], value["iyy"], value["iyz"]],
                              [value["ixz"], value["iyz"], value["izz"]]])
            rot = world_from_inertial[:3, :3]
            entry.update(mass=float(inertial.find("mass").text), com=world_from_inertial[:3, 3],
                         inertia=rot @ local @ rot.T)
        for collision in link.findall("collision"):
            entry["colliders"][collision.get("name")] = _shape(collision, world_from_link, path.parent)
        links[model.get("name")] = entry
    return links


def test_sdf_matches_mjcf(sdf_dirs):
    scene_dir, out = sdf_dirs
    assert_matches_mjcf(read_sdf(out / "scene.sdf"), mjcf_truth(scene_dir / "scene.xml"))


def test_sdf_world_has_gravity_timestep_and_version(sdf_dirs):
    _, out = sdf_dirs
    root = ET.parse(out / "scene.sdf").getroot()
    assert root.tag == "sdf" and root.get("version") == "1.9"
    world = root.find("world")
    np.testing.assert_allclose(_floats(world, "gravity"), [0, 0, -9.81])
    assert float(world.find("physics/max_step_size").text) == pytest.approx(0.002)


def test_sdf_keeps_per_collision_friction(mixed_scene_dir, tmp_path):
    export_scene(mixed_scene_dir, "sdf", tmp_path / "out")
    world = ET.parse(tmp_path / "out" / "scene.sdf").getroot().find("world")
    mu = {c.get("name"): float(c.find("surface/friction/ode/mu").text)
          for c in world.iter("collision")}
    assert mu["object_03_collision_00"] == pytest.approx(0.55)
    assert mu["object_00_collision"] == pytest.approx(0.8)
    assert mu["table_collision"] == pytest.approx(0.8)
