"""The sim tests' fixed tabletop (moved out of real2sim/sim/scene.py: only tests used it).

Mass properties go through the product's geometry/mass.compute_mass_properties, as
build_objects_geometry calls it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from real2sim.config import SceneConfig
from real2sim.geometry.mass import compute_mass_properties
from real2sim.sim.scene import SceneObject
from real2sim.sim.write import place_and_write_scene
from real2sim.types import CameraIntrinsics, ObjectGeometry, TablePlane


def object_from_mesh(name: str, mesh: trimesh.Trimesh, table_from_body: np.ndarray,
                     density_kg_m3: float, rgba: tuple[float, float, float, float],
                     collision_parts: list | None = None) -> SceneObject:
    """A SceneObject from one watertight trimesh in its body frame; collision_parts default
    to its convex hull. Raises GeometryError for a mesh that is not watertight."""
    mass = compute_mass_properties(mesh, density_kg_m3, name)
    parts = [mesh.convex_hull] if collision_parts is None else list(collision_parts)
    geometry = ObjectGeometry(visual=mesh.copy(), collision_parts=parts, mass=mass)
    return SceneObject(name=name, table_from_body=np.asarray(table_from_body, dtype=float),
                       geometry=geometry, rgba=tuple(float(c) for c in rgba))


def _translation(x: float, y: float, z: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = [x, y, z]
    return pose


def example_scene(camera_height_m: float = 0.6):
    """Two boxes and a cylinder resting on a 0.6 x 0.6 m table (top at z = 0), seen by a
    320 x 240 camera `camera_height_m` above the origin looking straight down (OpenCV axes:
    x = table x, y = table -y). Returns (TablePlane, [SceneObject], CameraIntrinsics,
    table_from_cam (4, 4))."""
    objects = [
        object_from_mesh("object_00", trimesh.creation.box((0.06, 0.06, 0.06)),
                         _translation(-0.1, 0.0, 0.03), 500.0, (0.8, 0.2, 0.2, 1.0)),
        object_from_mesh("object_01", trimesh.creation.box((0.05, 0.08, 0.04)),
                         _translation(0.1, 0.0, 0.02), 700.0, (0.2, 0.8, 0.2, 1.0)),
        object_from_mesh("object_02", trimesh.creation.cylinder(0.03, 0.1, sections=24),
                         _translation(0.0, 0.1, 0.05), 300.0, (0.2, 0.2, 0.8, 1.0)),
    ]
    table_from_cam = _translation(0.0, 0.0, camera_height_m)
    table_from_cam[:3, :3] = np.diag([1.0, -1.0, -1.0])
    table = TablePlane(table_from_cam=table_from_cam, extent_table=(-0.3, 0.3, -0.3, 0.3),
                       plane_cam=np.array([0.0, 0.0, -1.0, camera_height_m]), inlier_count=1000)
    intrinsics = CameraIntrinsics(fx=300.0, fy=300.0, cx=159.5, cy=119.5, width=320, height=240)
    return table, objects, intrinsics, table_from_cam


def assemble_scene(table: TablePlane, objects: list[SceneObject], intrinsics: CameraIntrinsics,
                   table_from_cam: np.ndarray, cfg: SceneConfig, out_dir: str | Path,
                   scene_from_table: np.ndarray | None = None) -> Path:
    """place_and_write_scene, returning only the scene.xml path."""
    return place_and_write_scene(table, objects, intrinsics, table_from_cam, cfg, out_dir,
                                 scene_from_table)[0]
