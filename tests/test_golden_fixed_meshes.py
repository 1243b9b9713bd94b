"""Golden scene built from fixed meshes straight into the scene builder (no network, no
perception), so retraining or perception changes never churn it. Mass properties go through
the product's path (geometry/mass.compute_mass_properties, as build_objects_geometry calls it),
so a wrong density or mass formula in the product changes the scene and fails the golden."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from real2sim.config import SceneConfig
from real2sim.geometry.mass import compute_mass_properties
from real2sim.sim.scene import SceneObject
from real2sim.sim.write import place_and_write_scene
from real2sim.testing import assert_scenes_close
from real2sim.types import CameraIntrinsics, ObjectGeometry, TablePlane

GOLDEN = Path(__file__).resolve().parent / "golden" / "fixed_meshes"
TOLERANCES = {"pos_tol": 0.001, "rot_tol": 1.0, "mass_rtol": 0.01}
CAMERA_HEIGHT_M = 0.6


def _translation(x: float, y: float, z: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = [x, y, z]
    return pose


def fixed_objects(density_scale: float = 1.0) -> list[SceneObject]:
    """Two boxes and a cylinder resting on the table (top at z = 0), table frame, metres;
    densities 500, 700 and 300 kg/m^3 times `density_scale`."""
    shapes = [
        ("object_00", trimesh.creation.box((0.06, 0.06, 0.06)), (-0.1, 0.0, 0.03), 500.0,
         (0.8, 0.2, 0.2, 1.0)),
        ("object_01", trimesh.creation.box((0.05, 0.08, 0.04)), (0.1, 0.0, 0.02), 700.0,
         (0.2, 0.8, 0.2, 1.0)),
        ("object_02", trimesh.creation.cylinder(0.03, 0.1, sections=24), (0.0, 0.1, 0.05), 300.0,
         (0.2, 0.2, 0.8, 1.0)),
    ]
    objects = []
    for name, mesh, position, density, rgba in shapes:
        mass = compute_mass_properties(mesh, density * density_scale, name)
        geometry = ObjectGeometry(visual=mesh, collision_parts=[mesh.convex_hull], mass=mass)
        objects.append(SceneObject(name, _translation(*position), geometry, rgba))
    return objects


def write_fixed_scene(out_dir: Path, density_scale: float = 1.0) -> Path:
    """The fixed scene on a 0.6 x 0.6 m table seen by a 320 x 240 camera 0.6 m above the
    origin looking straight down (OpenCV axes: x = table x, y = table -y); returns scene.xml."""
    table_from_cam = _translation(0.0, 0.0, CAMERA_HEIGHT_M)
    table_from_cam[:3, :3] = np.diag([1.0, -1.0, -1.0])
    table = TablePlane(table_from_cam, (-0.3, 0.3, -0.3, 0.3),
                       np.array([0.0, 0.0, -1.0, CAMERA_HEIGHT_M]), 1000)
    intrinsics = CameraIntrinsics(fx=300.0, fy=300.0, cx=159.5, cy=119.5, width=320, height=240)
    xml, _ = place_and_write_scene(table, fixed_objects(density_scale), intrinsics,
                                   table_from_cam, SceneConfig(), out_dir)
    return xml


def test_fixed_mesh_scene_matches_golden(tmp_path, golden_scene):
    xml = write_fixed_scene(tmp_path)
    golden_scene(xml.parent, "fixed_meshes", **TOLERANCES)


@pytest.mark.parametrize("density_scale", [2.0, 0.5])
def test_wrong_density_fails_the_golden(tmp_path, density_scale):
    # Compared directly (not through golden_scene), so --update-golden never writes this scene.
    xml = write_fixed_scene(tmp_path, density_scale)
    with pytest.raises(AssertionError, match="mass"):
        assert_scenes_close(xml.parent, GOLDEN, **TOLERANCES)
