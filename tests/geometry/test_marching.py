import numpy as np
import pytest
from scipy import ndimage

from real2sim.config import MeshConfig
from real2sim.errors import GeometryError
from real2sim.geometry.marching import extract_mesh
from real2sim.types import OccupancyGrid

EXACT = MeshConfig(occupancy_blur_voxels=0.0)  # the tests of the index -> metres mapping


def test_blur_removes_carving_noise_and_keeps_volume(grids):
    rng = np.random.default_rng(0)
    clean = grids.box((16, 14, 12))
    noisy = clean.occupancy.copy()
    inside = noisy > 0.5
    shell = inside & ~ndimage.binary_erosion(inside)
    noisy[shell & (rng.random(noisy.shape) < 0.3)] = 0.0  # pits, like free-space carving noise
    noisy_grid = OccupancyGrid(noisy, clean.origin_box, clean.voxel_size)
    rough = extract_mesh(noisy_grid, EXACT)
    smooth = extract_mesh(noisy_grid, MeshConfig(occupancy_blur_voxels=1.0))
    assert smooth.area < 0.8 * rough.area
    blurred_clean = extract_mesh(clean, MeshConfig(occupancy_blur_voxels=1.0))
    assert smooth.volume == pytest.approx(rough.volume, rel=0.15)
    assert blurred_clean.volume == pytest.approx(extract_mesh(clean, EXACT).volume, rel=0.15)


def test_sphere_is_watertight_with_analytic_volume(grids):
    mesh = extract_mesh(grids.sphere(20, 7.0), EXACT)
    assert mesh.is_watertight and mesh.is_winding_consistent
    analytic = 4 / 3 * np.pi * (7.0 * grids.voxel_m) ** 3
    assert mesh.volume == pytest.approx(analytic, rel=0.03)


def test_normals_point_outwards(grids):
    mesh = extract_mesh(grids.sphere(16, 5.0), EXACT)
    assert mesh.volume > 0
    outward = np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles_center - mesh.centroid)
    assert (outward > 0).mean() > 0.99


def test_vertices_are_in_box_frame(grids):
    # A 10 x 6 x 8 voxel box centred on the origin spans +-extent/2 in the box frame.
    mesh = extract_mesh(grids.box((10, 6, 8)), EXACT)
    np.testing.assert_allclose(mesh.bounds[1], np.array([10, 6, 8]) * grids.voxel_m / 2, atol=1e-8)
    np.testing.assert_allclose(mesh.bounds[0], -np.array([10, 6, 8]) * grids.voxel_m / 2, atol=1e-8)


def test_object_touching_grid_border_is_closed():
    grid = OccupancyGrid(np.ones((6, 5, 4), np.float32), np.array([0.1, 0.2, 0.3]), 0.01)
    mesh = extract_mesh(grid, EXACT)
    assert mesh.is_watertight and mesh.volume > 0
    np.testing.assert_allclose(mesh.bounds[0], [0.095, 0.195, 0.295], atol=1e-8)


def test_flakes_below_min_volume_are_dropped(grids):
    occ = np.zeros((16, 16, 16), np.float32)
    occ[2:10, 2:10, 2:10] = 1.0  # the object
    occ[13, 13, 13] = 1.0  # a one-voxel flake
    grid = grids.centred(occ)
    kept = extract_mesh(grid, MeshConfig(min_volume_m3=2 * grids.voxel_m ** 3, occupancy_blur_voxels=0.0))
    assert kept.body_count == 1
    both = extract_mesh(grid, MeshConfig(min_volume_m3=0.0, occupancy_blur_voxels=0.0))
    assert both.body_count == 2


def test_empty_grid_raises_naming_the_object(grids):
    grid = grids.centred(np.full((8, 8, 8), 0.2, np.float32))
    with pytest.raises(GeometryError, match="object_03"):
        extract_mesh(grid, EXACT, name="object_03")


def test_bad_iso_level_raises(grids):
    with pytest.raises(GeometryError, match="iso_level"):
        extract_mesh(grids.sphere(10, 3.0), MeshConfig(iso_level=1.5))


def dish(floor_occupancy: float = 0.6) -> OccupancyGrid:
    """A square dish: walls three voxels thick at 1.0 round a floor one voxel thick at
    `floor_occupancy`, like a learned plate (4 mm voxels, floor 8.8 cm wide)."""
    occ = np.zeros((32, 32, 12), np.float32)
    occ[2:30, 2:30, 3:10] = 1.0
    occ[5:27, 5:27, 3:10] = 0.0
    occ[2:30, 2:30, 2] = floor_occupancy
    return OccupancyGrid(occ, np.zeros(3), 0.004)


def floor_hits(mesh) -> int:
    """Surfaces a ray straight down the dish's middle crosses below the rim (2: a floor)."""
    centre = mesh.bounds.mean(axis=0)
    origin = np.array([centre[0], centre[1], mesh.bounds[1, 2] + 0.01])
    return len(mesh.ray.intersects_location([origin], [[0.0, 0.0, -1.0]])[0])


def test_a_one_voxel_floor_survives_the_blur():
    """The blur used to erase a learned plate's one-voxel floor (7 of 27 dev containers had
    none); restore_sheets puts it back about one voxel thick."""
    grid = dish()
    kept = extract_mesh(grid, MeshConfig())
    erased = extract_mesh(grid, MeshConfig(sheet_min_area_m2=0.0))
    assert floor_hits(erased) == 0
    assert floor_hits(kept) == 2
    assert kept.is_watertight
    floor_z = kept.vertices[:, 2][np.abs(kept.vertices[:, :2] - 0.062).max(axis=1) < 0.02]
    assert floor_z.max() - floor_z.min() == pytest.approx(0.004, abs=0.0025)  # ~one voxel


def test_small_thin_patches_and_solids_are_left_to_the_blur(grids):
    """Only patches of at least sheet_min_area_m2 come back: a solid box, a box with a fin
    one voxel thick (3 x 2 voxels either side) and the dish under a bar above its floor's
    area mesh exactly as without restore_sheets."""
    occ = grids.box((16, 14, 12)).occupancy.copy()
    solid = extract_mesh(OccupancyGrid(occ, np.zeros(3), 0.004), MeshConfig())
    np.testing.assert_array_equal(
        solid.vertices,
        extract_mesh(OccupancyGrid(occ, np.zeros(3), 0.004),
                     MeshConfig(sheet_min_area_m2=0.0)).vertices)
    occ[8:11, 7, :] = np.maximum(occ[8:11, 7, :], 0.6)  # a fin one voxel thick
    fin = OccupancyGrid(occ, np.zeros(3), 0.004)
    np.testing.assert_array_equal(extract_mesh(fin, MeshConfig()).vertices,
                                  extract_mesh(fin, MeshConfig(sheet_min_area_m2=0.0)).vertices)
    assert extract_mesh(dish(), MeshConfig(sheet_min_area_m2=1.0)).volume == pytest.approx(
        extract_mesh(dish(), MeshConfig(sheet_min_area_m2=0.0)).volume)
