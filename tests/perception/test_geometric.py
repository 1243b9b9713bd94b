import numpy as np
import pytest
from PIL import Image

from perception_scenes import SHARED_REAL, Box, Cylinder, Scene, load_real, render_scene
from real2sim.config import PerceptionConfig
from real2sim.perception.geometric import perceive_geometric

CFG = PerceptionConfig()


def test_two_objects_end_to_end(two_touching_boxes):
    frame, gt, _ = render_scene(two_touching_boxes, noise_m=0.0005)
    frame.depth_m[:3, :5] = 0.0  # some invalid pixels
    result = perceive_geometric(frame, CFG)
    assert len(result.objects) == 2
    xs = [o.box.center[0] for o in result.objects]
    assert xs == sorted(xs)
    assert result.labels.dtype == np.int32 and result.labels.shape == frame.depth_m.shape
    assert np.all(result.labels[:3, :5] == -1)
    for k, obj in enumerate(result.objects):
        assert np.all(result.labels.reshape(-1)[obj.pixel_indices] == k + 1)
        assert obj.points_table.shape == (len(obj.pixel_indices), 3)
        assert obj.flags == []
    red, blue = result.objects  # red is at x < 0
    assert red.mean_color[0] > 0.6 and blue.mean_color[2] > 0.6
    np.testing.assert_allclose(red.box.extents, [0.08, 0.06, 0.05], atol=0.006)
    np.testing.assert_allclose(blue.box.extents, [0.08, 0.06, 0.07], atol=0.006)
    for obj, true_volume in ((red, 0.08 * 0.06 * 0.05), (blue, 0.08 * 0.06 * 0.07)):
        volume = (obj.grid.occupancy > 0.5).sum() * obj.grid.voxel_size ** 3
        assert volume == pytest.approx(true_volume, rel=0.25)
    assert set(result.timings_s) >= {"backproject", "denoise", "plane", "segment", "boxes",
                                     "completion"}


def test_observed_only_mode_and_determinism(one_box):
    frame, _, _ = render_scene(one_box, noise_m=0.001)
    a = perceive_geometric(frame, CFG, complete=False)
    b = perceive_geometric(frame, CFG, complete=False)
    assert len(a.objects) == 1
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.objects[0].box.rotation, b.objects[0].box.rotation)
    np.testing.assert_array_equal(a.objects[0].grid.occupancy, b.objects[0].grid.occupancy)
    yaw = np.degrees(np.arctan2(a.objects[0].box.rotation[1, 0], a.objects[0].box.rotation[0, 0]))
    assert abs((yaw - 25.0 + 90) % 180 - 90) < 3.0


def test_border_and_small_flags():
    scene = Scene(shapes=[Box((-0.33, 0.0), (0.08, 0.08, 0.06), 0.0, (0.9, 0.1, 0.1)),
                          Cylinder((0.1, 0.0), 0.012, 0.025, (0.1, 0.1, 0.9))],
                  size=(240, 180), focal_px=216.0)
    result = perceive_geometric(render_scene(scene)[0],
                                PerceptionConfig(min_object_points=40, min_object_size_m=0.015))
    assert len(result.objects) == 2
    cut, small = result.objects
    assert "cut_by_border" in cut.flags and "small" not in cut.flags
    assert "small" in small.flags and "cut_by_border" not in small.flags


def test_bare_table_gives_no_objects():
    result = perceive_geometric(render_scene(Scene(), noise_m=0.001)[0], CFG)
    assert result.objects == [] and set(np.unique(result.labels)) == {-1, 0}


# ucn_demo_000004: 5 since issue 11 (thin objects): the flat red toy (13 mm) is found too
# sixdofgn_green_bowl: one bowl, its inside joined to its outside (segment.merge_hollow_insides)
REAL_COUNTS = {"sixdofgn_mustard": 1, "sixdofgn_cheezit": 1, "ucn_demo_000004": 5,
               "deepim_demo_000001": 5, "sixdofgn_green_bowl": 1}


@pytest.mark.parametrize("name", sorted(REAL_COUNTS))
def test_real_scene_object_count(name):
    result = perceive_geometric(load_real(name), CFG)
    assert len(result.objects) == REAL_COUNTS[name]
    for obj in result.objects:
        assert 0.02 < obj.box.extents.max() < 0.35  # household objects, not the table or a chair
        assert obj.box.center[2] - obj.box.extents[2] / 2 == pytest.approx(0.0, abs=0.01)


@pytest.mark.parametrize("name", ["sixdofgn_mustard", "sixdofgn_cheezit", "sixdofgn_green_bowl"])
def test_real_single_object_mask_iou(name):
    frame = load_real(name)
    gt = np.array(Image.open(SHARED_REAL / name / "gt" / "object_mask.png")) > 0
    result = perceive_geometric(frame, CFG)
    predicted = result.labels == 1
    assert (gt & predicted).sum() / (gt | predicted).sum() > 0.7


def test_a_small_object_alone_is_kept_by_the_lower_bar():
    # a chess-piece-sized box (3 x 3 x 2 cm) 0.95 m from the camera: 90-110 voxels of 4 mm,
    # under the 150 an object needs, over the 50 one standing alone needs (segment.py)
    scene = Scene(shapes=[Box((0.05, 0.05), (0.03, 0.03, 0.02), 20.0, (0.6, 0.4, 0.2))],
                  size=(400, 300), focal_px=360.0, eye=(0.0, -0.7, 0.65))
    frame = render_scene(scene, noise_m=0.0005)[0]
    assert len(perceive_geometric(frame, CFG).objects) == 1
    one_bar = PerceptionConfig(min_isolated_object_points=CFG.min_object_points)
    assert perceive_geometric(frame, one_bar).objects == []
    # the same piece held 4 cm above the table (a raised part of something larger, seen in
    # part) does not stand on the support: the lower bar does not apply
    scene.shapes[0] = Box((0.05, 0.05), (0.03, 0.03, 0.02), 20.0, (0.6, 0.4, 0.2), base_z=0.04)
    assert perceive_geometric(render_scene(scene, noise_m=0.0005)[0], CFG).objects == []


def _square(shape, r0, c0, n):
    rows, cols = np.mgrid[r0:r0 + n, c0:c0 + n]
    return (rows * shape[1] + cols).reshape(-1)


def test_a_lone_component_has_no_real_neighbour_within_the_isolation_distance():
    from real2sim.perception.standing import ISOLATION_PX, SPECK_POINTS, stands_alone
    shape = (60, 60)
    labels = np.full(shape[0] * shape[1], -1)
    piece = _square(shape, 10, 10, 10)
    labels[piece] = 0
    labels[_square(shape, 10, 20 + ISOLATION_PX - 2, 10)] = 1  # across a 4-pixel hole
    labels[_square(shape, 40, 40, 10)] = 2  # far away
    sizes = np.bincount(labels[labels >= 0])
    assert not stands_alone(0, piece, labels, sizes, shape)
    assert stands_alone(2, _square(shape, 40, 40, 10), labels, sizes, shape)
    labels[labels == 1] = -1
    labels[_square(shape, 10, 21, 2)] = 3  # a speck beside it does not count
    sizes = np.bincount(labels[labels >= 0])
    assert sizes[3] < SPECK_POINTS and stands_alone(0, piece, labels, sizes, shape)


def test_a_sharp_rim_tells_a_block_from_a_swell_of_the_table():
    from real2sim.perception.standing import sharp_rim
    shape = (60, 60)
    support = np.zeros(shape[0] * shape[1])  # the table at height 0 all round
    inside = _square(shape, 20, 20, 20)
    support[inside] = np.nan
    rows, cols = np.divmod(inside, shape[1])
    block = np.full(len(inside), 0.012)  # a 12 mm block: its outline steps up at once
    radius = np.hypot(rows - 29.5, cols - 29.5)
    swell = 0.012 * np.exp(-(radius / 7.0) ** 2)  # rises gradually from ~1 mm at its edge
    assert sharp_rim(inside, block, support, shape)
    assert not sharp_rim(inside, swell, support, shape)


def test_only_a_cluster_rising_towards_the_border_reaches_in_from_it():
    from real2sim.perception.segment import reaches_in_from_border
    shape = (40, 40)
    pixels = _square(shape, 30, 10, 10)  # rows 30-39: cut by the bottom border
    rows = pixels // shape[1]
    rng = np.random.default_rng(0)
    flat_top = 0.05 + rng.normal(0, 0.0005, len(pixels))  # level within the noise
    arm = 0.05 + 0.004 * (rows - 30)  # rising 36 mm towards the border
    assert not reaches_in_from_border(pixels, flat_top, shape, 3)
    assert reaches_in_from_border(pixels, arm, shape, 3)
    assert not reaches_in_from_border(_square(shape, 10, 10, 10), arm, shape, 3)  # not cut


def _stripes(n_stripes, facing=None):
    """A 20 x (10 * n_stripes) grid of points cut into vertical stripes of alternating colour:
    (labels, colours, normals, grid edges, colour-only flags)."""
    rows, cols = np.mgrid[0:20, 0:10 * n_stripes]
    labels = (cols // 10).reshape(-1)
    colours = np.where((labels % 2 == 0)[:, None], [0.9, 0.8, 0.1], [0.1, 0.2, 0.8])
    normals = np.tile([0.0, 0.0, 1.0], (len(labels), 1)) if facing is None \
        else np.asarray(facing, float)[labels]
    index = (rows * cols.shape[1] + cols)
    edges = np.concatenate([np.stack([index[:, :-1].ravel(), index[:, 1:].ravel()], 1),
                            np.stack([index[:-1].ravel(), index[1:].ravel()], 1)])
    colour_only = labels[edges[:, 0]] != labels[edges[:, 1]]
    return labels, colours, normals, edges, colour_only


def test_stripes_of_one_surface_join_and_three_pieces_do_not():
    from real2sim.perception.segment import merge_repeated_colours
    merged = merge_repeated_colours(*_stripes(5))
    assert len(np.unique(merged)) == 1  # five alternating stripes: one printed surface
    # an object on a uniform surface that it splits in two: the colour does not alternate
    assert len(np.unique(merge_repeated_colours(*_stripes(3)))) == 3
    # a bin's rim and wall faces alternate in colour but face different ways
    up, side = [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]
    walls = merge_repeated_colours(*_stripes(4, facing=[up, side, up, side]))
    assert len(np.unique(walls)) == 4
