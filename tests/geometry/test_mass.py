import numpy as np
import pytest
import trimesh

from real2sim.errors import GeometryError
from real2sim.geometry.mass import compute_mass_properties


def test_box_matches_analytic_inertia():
    size = np.array([0.1, 0.2, 0.3])
    box = trimesh.creation.box(size)
    box.apply_translation([0.01, -0.02, 0.03])
    props = compute_mass_properties(box, 500.0)
    mass = 500.0 * size.prod()
    assert props.mass == pytest.approx(mass)
    assert props.volume_m3 == pytest.approx(size.prod())
    np.testing.assert_allclose(props.com, [0.01, -0.02, 0.03], atol=1e-12)
    a, b, c = size ** 2
    expected = mass / 12 * np.diag([b + c, a + c, a + b])
    np.testing.assert_allclose(props.inertia, expected, rtol=1e-9, atol=1e-15)


def test_rotated_box_inertia_is_in_body_frame():
    size = np.array([0.1, 0.2, 0.3])
    rot = trimesh.transformations.rotation_matrix(0.4, [0, 0, 1])
    box = trimesh.creation.box(size, transform=rot)
    props = compute_mass_properties(box, 1000.0)
    mass = 1000.0 * size.prod()
    a, b, c = size ** 2
    local = mass / 12 * np.diag([b + c, a + c, a + b])
    r = rot[:3, :3]
    np.testing.assert_allclose(props.inertia, r @ local @ r.T, rtol=1e-9, atol=1e-15)


def test_cylinder_matches_analytic_inertia():
    radius, height, density = 0.03, 0.12, 800.0
    cyl = trimesh.creation.cylinder(radius=radius, height=height, sections=256)
    props = compute_mass_properties(cyl, density)
    mass = density * np.pi * radius ** 2 * height
    assert props.mass == pytest.approx(mass, rel=1e-3)
    ixx = mass * (3 * radius ** 2 + height ** 2) / 12
    izz = mass * radius ** 2 / 2
    np.testing.assert_allclose(np.diag(props.inertia), [ixx, ixx, izz], rtol=2e-3)
    assert np.abs(props.inertia - np.diag(np.diag(props.inertia))).max() < 1e-9


def test_open_mesh_is_rejected():
    box = trimesh.creation.box([0.1, 0.1, 0.1])
    box.update_faces(np.arange(12) > 0)
    with pytest.raises(GeometryError, match="watertight"):
        compute_mass_properties(box, 500.0, name="object_01")


def test_inside_out_mesh_is_rejected():
    box = trimesh.creation.box([0.1, 0.1, 0.1])
    box.invert()
    with pytest.raises(GeometryError, match="volume"):
        compute_mass_properties(box, 500.0)


def test_bad_density_is_rejected():
    with pytest.raises(GeometryError, match="density"):
        compute_mass_properties(trimesh.creation.box([0.1, 0.1, 0.1]), -1.0)
