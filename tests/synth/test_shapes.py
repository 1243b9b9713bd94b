"""Procedural shapes and library meshes are closed positive volumes in their object frame."""
from pathlib import Path

import numpy as np
import pytest

from real2sim.errors import GeometryError, InputFileError
from real2sim.synth.config import SHAPE_FAMILIES
from real2sim.synth.shapes import (list_mesh_files, load_library_mesh, make_shape, repair_mesh,
                                   sample_shape)

MESHES = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "meshes"


@pytest.mark.parametrize("family", SHAPE_FAMILIES)
def test_family_watertight_positive_volume(family):
    rng = np.random.default_rng(1)
    for _ in range(3):
        shape = make_shape(family, rng)
        mesh = shape.mesh
        assert mesh.is_watertight and mesh.is_volume and mesh.volume > 1e-6, family
        assert np.allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-6)  # object frame = box centre
        assert 0.01 < mesh.extents.max() < 0.26  # YCB-like sizes
        assert shape.symmetry in ("none", "axial_z", "spherical")


def test_cup_is_hollow_and_open():
    shape = make_shape("cup", np.random.default_rng(0))
    mesh = shape.mesh
    # much less volume than its solid hull, and a ray down the axis enters the cavity
    assert mesh.volume < 0.6 * mesh.convex_hull.volume
    assert not mesh.contains([[0.0, 0.0, mesh.bounds[1, 2] - 0.01]])[0]
    assert mesh.contains([[0.0, 0.0, mesh.bounds[0, 2] + 0.002]])[0]


def test_l_and_t_shapes_are_non_convex():
    rng = np.random.default_rng(2)
    for family in ("l_shape", "t_shape"):
        mesh = make_shape(family, rng).mesh
        assert mesh.volume < 0.9 * mesh.convex_hull.volume


def test_unknown_family_raises():
    with pytest.raises(GeometryError, match="unknown shape family"):
        make_shape("torus", np.random.default_rng(0))


def test_missing_meshes_dir(tmp_path):
    with pytest.raises(InputFileError, match="does not exist"):
        list_mesh_files(tmp_path / "nope")
    with pytest.raises(InputFileError, match="no .obj"):
        list_mesh_files(tmp_path)


def test_repair_closes_a_hole():
    import trimesh
    box = trimesh.creation.box((0.05, 0.06, 0.07)).subdivide().subdivide().subdivide()
    holed = trimesh.Trimesh(box.vertices, box.faces[5:], process=False)  # a small hole
    assert not holed.is_watertight
    fixed = repair_mesh(holed)
    assert fixed.is_watertight and fixed.is_volume
    assert fixed.volume == pytest.approx(box.volume, rel=0.05)


@pytest.mark.skipif(not MESHES.is_dir(), reason="../shared/data/meshes not available")
def test_ycb_meshes_repaired_watertight():
    import trimesh
    for path in list_mesh_files(MESHES):
        shape = load_library_mesh(str(path), 2000)
        assert shape.kind == f"mesh:{path.stem}"
        assert shape.mesh.is_watertight and shape.mesh.volume > 0, path.name
        assert len(shape.mesh.faces) <= 2000
        raw = trimesh.load(path, force="mesh")
        assert shape.mesh.volume == pytest.approx(abs(raw.volume), rel=0.05), path.name


@pytest.mark.skipif(not MESHES.is_dir(), reason="../shared/data/meshes not available")
def test_sample_shape_uses_library_when_asked():
    files = list_mesh_files(MESHES)
    shape = sample_shape(np.random.default_rng(0), (), files, 0.5, 2000)
    assert shape.kind.startswith("mesh:")
