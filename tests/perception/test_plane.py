import numpy as np
import pytest

from perception_scenes import Box, Scene, render_scene
from real2sim.config import PerceptionConfig
from real2sim.errors import PerceptionError
from real2sim.perception.backproject import backproject_depth
from real2sim.perception.plane import fit_support_plane
from real2sim.transforms import transform_points

CFG = PerceptionConfig()


def fit(scene: Scene, noise_m: float = 0.0):
    frame, _, gt_from_cam = render_scene(scene, noise_m=noise_m)
    points, colors, _ = backproject_depth(frame)
    return fit_support_plane(points, colors, frame, CFG), gt_from_cam, points


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b),
                                              -1, 1))))


@pytest.mark.parametrize("noise_m", [0.0, 0.002])
def test_table_normal_and_table_frame(noise_m):
    scene = Scene(shapes=[Box((0.0, 0.05), (0.1, 0.1, 0.1), 10.0, (0.9, 0.1, 0.1))])
    table, gt_from_cam, _ = fit(scene, noise_m)
    gt_up_cam = gt_from_cam[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    assert angle_deg(table.plane_cam[:3], gt_up_cam) < 0.5
    assert table.plane_cam[3] > 0  # normal towards the camera
    rot = table.table_from_cam[:3, :3]
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    # table z is the table normal, table x the camera x projected on the table
    np.testing.assert_allclose(rot[2], table.plane_cam[:3], atol=1e-12)
    assert abs(rot[0] @ table.plane_cam[:3]) < 1e-9 and rot[0, 0] > 0.99
    # origin is where the optical axis meets the table
    cam_origin_table = table.table_from_cam[:3, 3]
    axis_table = rot[:, 2]
    t = -cam_origin_table[2] / axis_table[2]
    np.testing.assert_allclose((cam_origin_table + t * axis_table)[:2], 0.0, atol=2e-3)
    # the camera height above the table matches the scene
    assert cam_origin_table[2] == pytest.approx(scene.eye[2], abs=3e-3)


def test_extent_covers_the_visible_table():
    table, gt_from_cam, points = fit(Scene())
    xmin, xmax, ymin, ymax = table.extent_table
    assert xmax - xmin > 0.3 and ymax - ymin > 0.3
    pw = transform_points(table.table_from_cam, points)
    assert np.mean(np.abs(pw[:, 2]) < 1e-3) > 0.95
    assert table.inlier_count > 0.9 * len(points)


def test_table_preferred_over_wall_behind():
    scene = Scene(table_half=(0.35, 0.25), wall_y=0.25, eye=(0.0, -0.55, 0.35))
    frame, _, gt = render_scene(scene)
    points, colors, _ = backproject_depth(frame)
    wall_share = np.mean(transform_points(gt, points)[:, 2] > 0.001)
    assert wall_share > 0.2  # the wall is a real competitor
    table = fit_support_plane(points, colors, frame, CFG)
    gt_up_cam = gt[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    assert angle_deg(table.plane_cam[:3], gt_up_cam) < 1.0


def test_no_table_raises_perception_error():
    # no plane at all: scattered depths (a plane seen from any side could be a table, since
    # the support is found for any camera roll: a ceiling from below is not refused any more)
    frame, _, _ = render_scene(Scene())
    frame.depth_m = np.random.default_rng(0).uniform(0.3, 2.0, frame.depth_m.shape).astype(
        np.float32)
    points, colors, _ = backproject_depth(frame)
    with pytest.raises(PerceptionError, match="no table plane found"):
        fit_support_plane(points, colors, frame, CFG)
    with pytest.raises(PerceptionError, match="valid points"):
        fit_support_plane(points[:2], None, frame, CFG)


def test_deterministic():
    a, _, _ = fit(Scene(shapes=[Box((0.0, 0.0), (0.1, 0.1, 0.1), 0.0, (1, 0, 0))]), 0.002)
    b, _, _ = fit(Scene(shapes=[Box((0.0, 0.0), (0.1, 0.1, 0.1), 0.0, (1, 0, 0))]), 0.002)
    np.testing.assert_array_equal(a.table_from_cam, b.table_from_cam)


@pytest.mark.parametrize("roll_deg", [0.0, 90.0, 180.0])
def test_top_down_camera_at_any_roll_finds_the_table(roll_deg):
    # straight down (5 mm off the vertical), the image rotated about the optical axis;
    # roll 180 is the upside-down view the old "normal points up in the image" test refused
    scene = Scene(shapes=[Box((0.05, 0.02), (0.08, 0.06, 0.05), 10.0, (0.8, 0.2, 0.2))],
                  eye=(0.0, -0.005, 0.6), roll_deg=roll_deg)
    table, gt_from_cam, _ = fit(scene, 0.001)
    gt_up_cam = gt_from_cam[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    assert angle_deg(table.plane_cam[:3], gt_up_cam) < 1.0
    assert table.table_from_cam[2, 3] == pytest.approx(0.6, abs=5e-3)


def test_ransac_plane_is_the_same_on_every_run_and_finds_the_plane():
    from real2sim.perception.plane import fit_plane_ransac

    rng = np.random.default_rng(3)
    table = np.c_[rng.uniform(-0.5, 0.5, (15000, 2)), rng.normal(0.0, 0.002, 15000)]
    clutter = rng.uniform([-0.5, -0.5, 0.02], [0.5, 0.5, 0.4], (5000, 3))
    points = np.vstack([table, clutter]) @ np.array([[1, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]]).T
    runs = [fit_plane_ransac(points, 0.008, 300, seed) for seed in (11, 11, 11)]
    for plane, inliers in runs[1:]:
        assert np.array_equal(plane, runs[0][0]) and np.array_equal(inliers, runs[0][1])
    plane, inliers = runs[0]
    assert abs(abs(plane[:3] @ np.array([0.0, -0.6, 0.8])) - 1.0) < 1e-3
    assert 14000 < len(inliers) < 15500


def test_the_support_plane_measures_the_depth_noise():
    # TablePlane.noise_m (median, p90 of the inliers' distance to the plane) is what the
    # primitive fits are allowed of their own points (collision.noise_scale).
    scene = Scene(shapes=[Box((0.0, 0.05), (0.1, 0.1, 0.1), 10.0, (0.9, 0.1, 0.1))])
    exact, _, _ = fit(scene)
    low, _, _ = fit(scene, 0.002)
    high, _, _ = fit(scene, 0.004)
    assert exact.noise_m[1] < 2e-4
    # Gaussian depth noise: median |e| = 0.67 sigma along the ray, less along the normal
    assert 0.0005 < low.noise_m[0] < 0.0014 and low.noise_m[1] > 1.5 * low.noise_m[0]
    assert high.noise_m[0] == pytest.approx(2 * low.noise_m[0], rel=0.25)


def test_a_large_slab_filling_the_centre_is_not_the_table():
    # Seen close up, the 36 x 30 cm top of an 8 cm box holds the image centre better than
    # the table around it (centrality alone picks the top), but the table lies 8 cm under
    # the top's plane: what holds things up has little of the scene just under it.
    from real2sim.perception.plane import fit_plane_lstsq, score_candidate
    scene = Scene(shapes=[Box((0.0, 0.0), (0.36, 0.3, 0.08), 0.0, (0.6, 0.3, 0.2))],
                  eye=(0.0, -0.3, 0.5))
    frame, _, gt = render_scene(scene)
    points, colors, _ = backproject_depth(frame)
    height = transform_points(gt, points)[:, 2]
    top, floor = points[np.abs(height - 0.08) < 1e-3], points[np.abs(height) < 1e-3]
    top_plane, floor_plane = fit_plane_lstsq(top), fit_plane_lstsq(floor)
    assert score_candidate(top_plane, top, frame) > score_candidate(floor_plane, floor, frame)
    assert score_candidate(top_plane, top, frame, points @ top_plane[:3] + top_plane[3]) < \
        score_candidate(floor_plane, floor, frame, points @ floor_plane[:3] + floor_plane[3])
    table = fit_support_plane(points, colors, frame, CFG)
    assert table.plane_cam[3] == pytest.approx(0.5, abs=3e-3)  # the camera's height


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (2, 2), (5, 1), (23, 31)])
def test_close_3x3_is_scipys_binary_closing(shape):
    from scipy import ndimage
    from real2sim.perception.plane import close_3x3
    rng = np.random.default_rng(sum(shape))
    for share in (0.0, 0.3, 0.7, 1.0):
        mask = rng.random(shape) < share
        expected = ndimage.binary_closing(mask, np.ones((3, 3), bool))
        assert np.array_equal(close_3x3(mask), expected)
