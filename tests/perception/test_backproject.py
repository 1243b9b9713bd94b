import numpy as np
import pytest

from real2sim.errors import DepthError
from real2sim.perception.backproject import backproject_depth, project_points
from real2sim.types import CameraIntrinsics, RGBDFrame


def make_frame(depth_m: np.ndarray) -> RGBDFrame:
    h, w = depth_m.shape
    color = np.arange(h * w * 3, dtype=np.int64).reshape(h, w, 3) % 256
    return RGBDFrame(color.astype(np.uint8), depth_m.astype(np.float32),
                     CameraIntrinsics(50.0, 60.0, 3.5, 2.5, w, h))


def test_backproject_inverts_projection_and_skips_invalid():
    depth = np.full((6, 8), 0.5, np.float32)
    depth[1, 2] = 0.0
    depth[4, 7] = np.nan
    frame = make_frame(depth)
    points, colors, idx = backproject_depth(frame)
    assert points.shape == (46, 3) and points.dtype == np.float64
    assert 1 * 8 + 2 not in idx and 4 * 8 + 7 not in idx
    assert np.all(np.diff(idx) > 0)
    u, v = project_points(points, frame)
    rows, cols = np.divmod(idx, 8)
    np.testing.assert_allclose(u, cols, atol=1e-9)
    np.testing.assert_allclose(v, rows, atol=1e-9)
    np.testing.assert_allclose(points[:, 2], 0.5)
    np.testing.assert_allclose(colors, frame.color.reshape(-1, 3)[idx] / 255.0)
    assert colors.min() >= 0 and colors.max() <= 1


def test_principal_point_maps_to_optical_axis():
    depth = np.zeros((6, 8), np.float32)
    depth[2:4, 3:5] = 1.0
    points, _, _ = backproject_depth(make_frame(depth))
    np.testing.assert_allclose(points[:, :2].mean(axis=0), 0.0, atol=1e-12)


def test_wrong_shapes_raise_depth_error():
    frame = make_frame(np.ones((6, 8)))
    frame.depth_m = np.ones((6, 8, 1), np.float32)
    with pytest.raises(DepthError, match="expected"):
        backproject_depth(frame)
    frame.depth_m = np.ones((5, 8), np.float32)
    with pytest.raises(DepthError, match="registered"):
        backproject_depth(frame)
