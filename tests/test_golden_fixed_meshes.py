"""Golden scene built from fixed meshes straight into the scene builder (no network, no
perception), so retraining or perception changes never churn it."""
from __future__ import annotations

from real2sim.config import SceneConfig
from real2sim.sim.scene import example_scene
from real2sim.sim.write import assemble_scene


def test_fixed_mesh_scene_matches_golden(tmp_path, golden_scene):
    table, objects, intrinsics, world_from_cam = example_scene()
    xml = assemble_scene(table, objects, intrinsics, world_from_cam, SceneConfig(), tmp_path)
    golden_scene(xml.parent, "fixed_meshes", pos_tol=0.001, rot_tol=1.0, mass_rtol=0.01)
