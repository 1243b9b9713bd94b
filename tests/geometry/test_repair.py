import numpy as np
import pytest
import trimesh

from real2sim.config import MeshConfig
from real2sim.geometry.marching import extract_mesh
from real2sim.geometry.repair import (fill_boundary_loops, is_solid, make_watertight,
                                      repair_mesh_file)


def holed_sphere() -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    mesh.update_faces(np.arange(len(mesh.faces)) > 5)  # one hole of 6 faces
    mesh.update_faces(np.arange(len(mesh.faces)) != 400)  # and a second, single-face hole
    assert not mesh.is_watertight
    return mesh


def test_make_watertight_gives_a_solid_within_budget(grids):
    raw = extract_mesh(grids.sphere(20, 7.0), MeshConfig())
    cfg = MeshConfig(max_faces=400)
    mesh = make_watertight(raw, cfg)
    assert is_solid(mesh)
    assert len(mesh.faces) <= 420
    assert mesh.metadata["flags"] == []
    assert mesh.volume == pytest.approx(raw.volume, rel=0.05)


def test_make_watertight_keeps_concave_shapes(grids):
    raw = extract_mesh(grids.l_shape(), MeshConfig())
    mesh = make_watertight(raw, MeshConfig())
    assert is_solid(mesh)
    assert mesh.volume < 0.8 * mesh.convex_hull.volume  # not replaced by its hull


def test_repair_closes_holes():
    repaired = repair_mesh_file(holed_sphere())
    assert is_solid(repaired)
    full = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    assert repaired.volume == pytest.approx(full.volume, rel=0.01)


def test_fill_boundary_loops_handles_holes_sharing_a_vertex():
    mesh = holed_sphere()
    filled = fill_boundary_loops(mesh)
    assert filled.is_watertight and filled.is_winding_consistent


def test_watertight_mesh_is_unchanged_in_volume():
    box = trimesh.creation.box([0.1, 0.05, 0.02])
    assert repair_mesh_file(box).volume == pytest.approx(0.1 * 0.05 * 0.02, rel=1e-9)


@pytest.mark.parametrize("name", ["005_tomato_soup_can", "006_mustard_bottle",
                                  "009_gelatin_box"])
def test_ycb_scans_with_holes_become_watertight(name, shared_data_dir):
    path = shared_data_dir / "meshes" / f"{name}.obj"
    original = trimesh.load(path, force="mesh")
    assert not original.is_watertight
    repaired = repair_mesh_file(path)
    assert is_solid(repaired)
    assert "visual_hull_fallback" not in repaired.metadata["flags"]
    # The holes are tiny: closing them barely changes the enclosed volume.
    assert abs(repaired.volume - abs(original.volume)) / abs(original.volume) < 0.02
