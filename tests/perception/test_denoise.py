import numpy as np

from real2sim.config import PerceptionConfig
from real2sim.perception.denoise import remove_outliers, voxelize_points


def noisy_plane(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.linspace(-0.2, 0.2, 120), np.linspace(-0.2, 0.2, 120)), -1)
    plane = np.c_[g.reshape(-1, 2), np.full(120 * 120, 0.8)]
    flying = rng.uniform([-0.2, -0.2, 0.3], [0.2, 0.2, 0.7], size=(40, 3))
    return np.vstack([plane, flying]), np.arange(len(plane), len(plane) + 40)


def test_flying_points_are_removed_and_surface_kept():
    points, outliers = noisy_plane()
    colors = np.full_like(points, 0.5)
    idx = np.arange(len(points)) * 3
    kept_points, kept_colors, kept_idx, kept = remove_outliers(points, colors, idx,
                                                               PerceptionConfig())
    assert not np.isin(outliers, kept).any()
    assert np.isin(np.arange(120 * 120), kept).mean() > 0.99
    np.testing.assert_array_equal(kept_points, points[kept])
    np.testing.assert_array_equal(kept_idx, idx[kept])
    assert len(kept_colors) == len(kept)


def test_deterministic_and_order_independent_voxels():
    points, _ = noisy_plane()
    cfg = PerceptionConfig()
    a = remove_outliers(points, points, np.arange(len(points)), cfg)[3]
    b = remove_outliers(points, points, np.arange(len(points)), cfg)[3]
    np.testing.assert_array_equal(a, b)
    perm = np.random.default_rng(1).permutation(len(points))
    c1, _ = voxelize_points(points, 0.004)
    c2, _ = voxelize_points(points[perm], 0.004)
    np.testing.assert_allclose(c1, c2)


def test_empty_input():
    empty = np.zeros((0, 3))
    out = remove_outliers(empty, empty, np.zeros(0, np.int64), PerceptionConfig())
    assert len(out[3]) == 0
