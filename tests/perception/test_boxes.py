import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from real2sim.errors import PerceptionError
from real2sim.perception.boxes import (NOISE_BELOW_M, fit_min_area_rectangle,
                                       fit_min_volume_box, fit_min_volume_box_3d)


def box_points(extents, rotation, center, n=600, seed=0):
    """Points on the surface of a box (all 6 faces)."""
    rng = np.random.default_rng(seed)
    local = (rng.random((n, 3)) - 0.5) * extents
    face = rng.integers(0, 3, n)
    local[np.arange(n), face] = np.sign(local[np.arange(n), face]) * extents[face] / 2
    return local @ rotation.T + center


def yaw_matrix(deg):
    return Rotation.from_euler("z", deg, degrees=True).as_matrix()


def yaw_of(rotation):
    return np.degrees(np.arctan2(rotation[1, 0], rotation[0, 0]))


def yaw_error_deg(a, b):
    """Difference of box yaws modulo the box's 180-degree symmetry."""
    return abs((a - b + 90) % 180 - 90)


@pytest.mark.parametrize("yaw", [0.0, 17.0, 63.0, -40.0])
def test_upright_box_recovers_yaw_extents_and_rests_on_table(yaw):
    extents = np.array([0.12, 0.05, 0.07])
    points = box_points(extents, yaw_matrix(yaw), np.array([0.1, -0.05, 0.035]))
    points = points[points[:, 2] > 0.01]  # the bottom is never seen
    box = fit_min_volume_box(points, upright=True)
    np.testing.assert_allclose(box.extents, extents, atol=2e-3)
    assert yaw_error_deg(yaw_of(box.rotation), yaw) < 1.0
    assert box.center[2] - box.extents[2] / 2 == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(box.rotation[:, 2], [0, 0, 1])


def test_canonical_rotation_convention():
    points = box_points(np.array([0.04, 0.1, 0.06]), yaw_matrix(100.0), np.zeros(3) + 0.03)
    box = fit_min_volume_box(points)
    r = box.rotation
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-9)
    assert box.extents[0] >= box.extents[1]  # x is the longer horizontal edge
    assert r[0, 0] >= 0  # x points along +table x
    np.testing.assert_allclose(np.cross(r[:, 0], r[:, 1]), r[:, 2], atol=1e-12)


def test_box_3d_recovers_tilted_box():
    rot = Rotation.from_euler("xyz", [20, 35, 50], degrees=True).as_matrix()
    extents = np.array([0.1, 0.04, 0.06])
    box = fit_min_volume_box_3d(box_points(extents, rot, np.array([0.0, 0.1, 0.2])))
    assert sorted(box.extents) == pytest.approx(sorted(extents), abs=2e-3)
    assert abs(box.rotation[2, 2]) == pytest.approx(np.max(np.abs(rot[2])), abs=0.02)
    assert np.linalg.det(box.rotation) == pytest.approx(1.0)
    assert box.rotation[2, 2] > 0
    upright_false = fit_min_volume_box(box_points(extents, rot, np.zeros(3)), upright=False)
    assert upright_false.volume() == pytest.approx(np.prod(extents), rel=0.1)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(-180, 180))
def test_boxes_contain_points_and_beat_the_axis_aligned_box(seed, yaw):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(40, 3)) * [0.05, 0.02, 0.03] @ yaw_matrix(yaw).T + [0, 0, 0.1]
    upright = fit_min_volume_box(points)  # stands on the table: a few mm below is noise
    noise = points[:, 2].min() >= -NOISE_BELOW_M
    for box, inside in ((upright, points[points[:, 2] >= 0.0] if noise else points),
                        (fit_min_volume_box_3d(points), points)):
        local = (inside - box.center) @ box.rotation
        assert np.all(np.abs(local) <= box.extents / 2 + 1e-9)
    bottom = upright.center[2] - upright.extents[2] / 2
    assert bottom == pytest.approx(0.0 if noise else points[:, 2].min(), abs=1e-12)
    aabb_xy = np.prod(np.ptp(points[:, :2], axis=0))
    box = fit_min_volume_box(points)
    assert box.extents[0] * box.extents[1] <= aabb_xy + 1e-12
    assert fit_min_volume_box_3d(points).volume() <= np.prod(np.ptp(points, axis=0)) + 1e-12


def test_min_area_rectangle_of_a_rotated_rectangle():
    corners = np.array([[0, 0], [2, 0], [2, 1], [0, 1]], float) @ yaw_matrix(30)[:2, :2].T
    angle, centre, sizes = fit_min_area_rectangle(corners)
    assert np.prod(sizes) == pytest.approx(2.0)
    np.testing.assert_allclose(centre, corners.mean(axis=0), atol=1e-12)


def test_degenerate_inputs():
    with pytest.raises(PerceptionError, match="non-empty"):
        fit_min_volume_box(np.zeros((0, 3)))
    box = fit_min_volume_box(np.array([[0.0, 0.0, 0.05]]))
    assert np.all(box.extents > 0)
    flat = np.c_[np.random.default_rng(0).random((30, 2)), np.full(30, 0.02)]
    assert np.all(fit_min_volume_box_3d(flat).extents > 0)


def test_an_upright_box_stands_on_the_table_below_its_noisy_base():
    # a 6 cm cube on the table whose base points scatter +-3 mm around z = 0 (depth noise):
    # the box is the cube's height, not 3 mm deeper (it was then lifted out of the table)
    rng = np.random.default_rng(4)
    points = box_points(np.array([0.06, 0.06, 0.06]), np.eye(3), np.array([0.0, 0.0, 0.03]))
    base = np.abs(points[:, 2]) < 1e-3
    points[base, 2] += rng.uniform(-0.003, 0.003, base.sum())
    box = fit_min_volume_box(points)
    assert box.center[2] - box.extents[2] / 2 == pytest.approx(0.0, abs=1e-12)
    assert box.extents[2] == pytest.approx(0.06, abs=1e-6)
    # a point set reaching far below the table (a mesh centred on its own origin) keeps it
    low = points - [0.0, 0.0, 0.03]
    centred = fit_min_volume_box(low)
    assert centred.center[2] - centred.extents[2] / 2 == pytest.approx(low[:, 2].min())
    assert centred.center[2] + centred.extents[2] / 2 == pytest.approx(low[:, 2].max())

