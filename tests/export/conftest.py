"""Scenes to export: the golden example build (a capsule, hulls, footprint bases, table, floor)
and a small mixed scene written here (box, cylinder and sphere primitives, a hull object with
its own friction, a static wall, and a tilted, shifted scene frame so nothing is axis-aligned)."""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from real2sim.config import SceneConfig
from real2sim.geometry.mass import compute_mass_properties
from real2sim.sim.scene import SceneObject
from real2sim.sim.spec import build_spec
from real2sim.sim.write import write_scene
from real2sim.types import CameraIntrinsics, CollisionPrimitive, ObjectGeometry, StaticPart, TablePlane

sys.path.insert(0, str(Path(__file__).resolve().parent))  # export_checks.py

GOLDEN_EXAMPLE = Path(__file__).resolve().parents[1] / "golden" / "example_geometric"


def _pose(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])[:3, :3]
    pose[:3, 3] = [x, y, z]
    return pose


def _primitive_object(name: str, mesh: trimesh.Trimesh, kind: str, size, pose: np.ndarray,
                      rotation_body: np.ndarray | None = None) -> SceneObject:
    primitive = CollisionPrimitive(kind=kind, size=np.asarray(size, dtype=float),
                                   pos_body=np.zeros(3),
                                   rotation_body=np.eye(3) if rotation_body is None else rotation_body,
                                   rms_m=0.0, volume_error=0.0, accepted=True)
    geometry = ObjectGeometry(visual=mesh, collision_parts=[mesh.convex_hull],
                              mass=compute_mass_properties(mesh, 600.0, name), primitive=primitive)
    return SceneObject(name=name, table_from_body=pose, geometry=geometry, rgba=(0.8, 0.3, 0.2, 1.0))


def mixed_scene_objects() -> list[SceneObject]:
    box = trimesh.creation.box((0.06, 0.04, 0.03))
    cylinder = trimesh.creation.cylinder(0.025, 0.08, sections=32)
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    lying = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])[:3, :3]
    cylinder_lying = cylinder.copy()
    cylinder_lying.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    wedge = trimesh.convex.convex_hull(np.array(
        [[-0.03, -0.02, -0.02], [0.03, -0.02, -0.02], [-0.03, 0.02, -0.02], [0.03, 0.02, -0.02],
         [-0.03, -0.02, 0.02], [-0.03, 0.02, 0.02]]))
    hull_object = SceneObject(
        name="object_03", table_from_body=_pose(0.0, -0.12, 0.02, yaw=0.3),
        geometry=ObjectGeometry(visual=wedge, collision_parts=[wedge],
                                mass=compute_mass_properties(wedge, 400.0, "object_03")),
        rgba=(0.1, 0.5, 0.9, 1.0), friction=0.55)
    return [
        _primitive_object("object_00", box, "box", [0.03, 0.02, 0.015], _pose(-0.1, 0.0, 0.015, 0.4)),
        _primitive_object("object_01", cylinder_lying, "cylinder", [0.025, 0.04, 0.0],
                          _pose(0.1, 0.02, 0.025, -0.7), rotation_body=lying),
        _primitive_object("object_02", sphere, "sphere", [0.03, 0.0, 0.0], _pose(0.0, 0.12, 0.03)),
        hull_object,
    ]


def write_mixed_scene(out_dir: Path) -> Path:
    """The mixed scene's folder (scene.xml + meshes/), scene frame = table frame tilted 0.2 rad
    about x and shifted, so every exported pose has a rotation."""
    table_from_cam = _pose(0.0, 0.0, 0.6)
    table_from_cam[:3, :3] = np.diag([1.0, -1.0, -1.0])
    table = TablePlane(table_from_cam=table_from_cam, extent_table=(-0.3, 0.3, -0.3, 0.3),
                       plane_cam=np.array([0.0, 0.0, -1.0, 0.6]), inlier_count=1000)
    intrinsics = CameraIntrinsics(fx=300.0, fy=300.0, cx=159.5, cy=119.5, width=320, height=240)
    wall = np.array([[x, y, z] for x in (0.2, 0.21) for y in (-0.1, 0.1) for z in (0.0, 0.08)])
    statics = [StaticPart(name="static_00", reason="container_wall", hulls_table=[wall])]
    scene_from_table = trimesh.transformations.rotation_matrix(0.2, [1, 0, 0])
    scene_from_table[:3, 3] = [0.5, -0.2, 0.8]
    spec = build_spec(table, mixed_scene_objects(), intrinsics, table_from_cam, SceneConfig(),
                      scene_from_table=scene_from_table, statics=statics)
    out_dir.mkdir(parents=True)
    write_scene(spec, out_dir)
    return out_dir


@pytest.fixture(scope="session")
def golden_scene_dir(tmp_path_factory) -> Path:
    """A copy of the golden example build (tests/golden/example_geometric)."""
    target = tmp_path_factory.mktemp("golden") / "example"
    shutil.copytree(GOLDEN_EXAMPLE, target)
    return target


@pytest.fixture(scope="session")
def mixed_scene_dir(tmp_path_factory) -> Path:
    return write_mixed_scene(tmp_path_factory.mktemp("mixed") / "mixed")


@pytest.fixture(scope="session", params=["golden", "mixed"])
def scene_dir(request, golden_scene_dir, mixed_scene_dir) -> Path:
    """Each of the two scenes in turn."""
    return golden_scene_dir if request.param == "golden" else mixed_scene_dir
