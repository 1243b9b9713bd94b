"""measure_fidelity: depth error from input_camera and point-to-collision distances."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from real2sim.config import SceneConfig
from real2sim.errors import SimulationError
from real2sim.sim.fidelity import collision_mesh_scene, distance_to_parts, measure_fidelity
from real2sim.sim.render import render_camera
from real2sim.sim.write import load_model

from sim_scenes import assemble_scene, example_scene


def _surface_points_table(obj, count: int, offset_m: float = 0.0) -> np.ndarray:
    """(count, 3) points on the object's visual surface pushed `offset_m` along the normals,
    table frame (the scene frame of these scenes: no extrinsics)."""
    mesh = obj.geometry.visual
    points, faces = trimesh.sample.sample_surface(mesh, count, seed=0)
    points_body = points + offset_m * mesh.face_normals[faces]
    return points_body @ obj.table_from_body[:3, :3].T + obj.table_from_body[:3, 3]


@pytest.fixture()
def scene(tmp_path, offscreen):
    table, objects, intrinsics, cam = example_scene()
    xml = assemble_scene(table, objects, intrinsics, cam, SceneConfig(), tmp_path)
    model = load_model(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with offscreen():
        _, depth = render_camera(model, data, "input_camera", intrinsics.width, intrinsics.height)
    return xml, objects, intrinsics, depth


def test_perfect_input_has_zero_error(scene):
    xml, objects, intrinsics, depth = scene
    points = [_surface_points_table(obj, 300) for obj in objects]
    result = measure_fidelity(xml, depth, intrinsics, points)
    assert result["depth_mae_m"] == pytest.approx(0.0, abs=1e-5)
    assert result["depth_valid_pixels"] == intrinsics.width * intrinsics.height
    # Box hulls are exact; the 24-sided cylinder hull is its own visual mesh.
    assert result["point_to_collision_mean_m"] < 1e-5
    assert sorted(result["per_object"]) == ["object_00", "object_01", "object_02"]
    assert result["per_object"]["object_01"]["points"] == 300


def test_errors_are_measured_in_metres(scene):
    xml, objects, intrinsics, depth = scene
    shifted = depth + 0.01
    shifted[:10] = 0.0  # invalid input pixels are ignored
    points = {obj.name: _surface_points_table(obj, 300, offset_m=0.005) for obj in objects[:2]}
    result = measure_fidelity(xml, shifted, intrinsics, points)
    assert result["depth_mae_m"] == pytest.approx(0.01, abs=1e-4)
    assert result["depth_valid_pixels"] == intrinsics.width * (intrinsics.height - 10)
    # Points 5 mm outside the faces: 5 mm away from the (identical) collision hull.
    assert result["point_to_collision_mean_m"] == pytest.approx(0.005, abs=2e-4)
    assert result["point_to_collision_p95_m"] == pytest.approx(0.005, abs=5e-4)
    assert sorted(result["per_object"]) == ["object_00", "object_01"]


def test_points_inside_count_as_error():
    cube = trimesh.creation.box((0.1, 0.1, 0.1))
    dist = distance_to_parts(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.07], [0.0, 0.0, 0.04]]),
                             [cube])
    np.testing.assert_allclose(dist, [0.05, 0.02, 0.01], atol=1e-9)


def test_collision_meshes_follow_the_body(scene):
    xml, objects, _, _ = scene
    model = load_model(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    parts = collision_mesh_scene(model, data, "object_01")
    assert len(parts) == 1
    np.testing.assert_allclose(parts[0].bounds, [[0.075, -0.04, 0.0], [0.125, 0.04, 0.04]],
                               atol=1e-6)
    with pytest.raises(SimulationError, match="object_07"):
        collision_mesh_scene(model, data, "object_07")


def test_depth_size_mismatch_raises(scene):
    xml, _, intrinsics, depth = scene
    with pytest.raises(SimulationError, match="intrinsics"):
        measure_fidelity(xml, depth[:100], intrinsics, [])
