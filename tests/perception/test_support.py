"""What stands on the support (perception/support.py): bins, grippers, stacks, thin objects."""
import dataclasses

import numpy as np
import pytest

from perception_scenes import Box, Scene, render_scene
from real2sim.config import PerceptionConfig
from real2sim.perception.container_floor import (floor_clearance, floor_level, is_wide_floor,
                                                 objects_on_floor)
from real2sim.perception.denoise import count_voxels
from real2sim.perception.segment import is_object_sized
from real2sim.perception.geometric import perceive_geometric
from real2sim.perception.support import (classify_clusters, footprint_fill, inside_share, is_ring,
                                        static_hulls, with_floor_under)
from real2sim.types import StaticPart

CFG = PerceptionConfig()
GREY = (0.6, 0.6, 0.62)


def perceive(scene: Scene, noise_m: float = 0.001):
    frame, gt, _ = render_scene(scene, noise_m=noise_m)
    return perceive_geometric(frame, CFG, complete=False), gt


def bin_walls(half_x: float, half_y: float, height: float, t: float = 0.006) -> list[Box]:
    return [Box((sx * (half_x + t / 2), 0.0), (t, 2 * half_y + 2 * t, height), 0.0, GREY)
            for sx in (-1, 1)] + [Box((0.0, sy * (half_y + t / 2)), (2 * half_x, t, height), 0.0,
                                      GREY) for sy in (-1, 1)]


def test_bin_walls_are_background_and_static():
    inside = [Box((-0.05, 0.0), (0.06, 0.06, 0.05), 15.0, (0.9, 0.2, 0.1)),
              Box((0.06, 0.02), (0.05, 0.07, 0.04), -10.0, (0.1, 0.3, 0.9))]
    scene = Scene(shapes=bin_walls(0.15, 0.11, 0.07) + inside, size=(320, 240), focal_px=280)
    result, _ = perceive(scene)
    assert len(result.objects) == 2
    assert all(o.box.extents.max() < 0.1 for o in result.objects)  # no wall joined an object
    assert any(e.reason == "container_wall" for e in result.excluded)
    assert result.statics and result.statics[0].name == "static_00"
    assert result.statics[0].reason == "container_wall"


def test_gripper_at_the_border_is_excluded_and_listed():
    frame, _, table_from_cam = render_scene(Scene())
    k = frame.intrinsics
    ray = table_from_cam[:3, :3] @ np.array([(0 - k.cx) / k.fx, 0.0, 1.0])
    eye = table_from_cam[:3, 3]
    tip = eye + ray * (0.15 - eye[2]) / ray[2]  # where the left image border is 15 cm up
    gripper = Box((tip[0], tip[1]), (0.10, 0.05, 0.2), 0.0, (0.2, 0.2, 0.2), base_z=0.12)
    scene = Scene(shapes=[Box((0.02, 0.03), (0.08, 0.06, 0.07), 20.0, (0.2, 0.7, 0.3)),
                          gripper])
    result, _ = perceive(scene)
    assert len(result.objects) == 1
    assert [e.reason for e in result.excluded] == ["held_from_border"]
    assert result.excluded[0].pixel_count > 100
    assert not result.statics  # a gripper moves: not static geometry


def test_stack_of_two_boxes_gives_two_objects():
    scene = Scene(shapes=[Box((0.0, 0.0), (0.14, 0.10, 0.05), 0.0, (0.7, 0.6, 0.3)),
                          Box((0.0, 0.0), (0.07, 0.06, 0.05), 20.0, (0.7, 0.6, 0.3), base_z=0.05)])
    result, gt = perceive(scene)
    assert len(result.objects) == 2
    tops = sorted(float(o.box.center[2] + o.box.extents[2] / 2) for o in result.objects)
    assert abs(tops[0] - 0.05) < 0.008 and abs(tops[1] - 0.10) < 0.008


def test_six_millimetre_flat_box_is_found():
    scene = Scene(shapes=[Box((0.0, 0.02), (0.10, 0.07, 0.006), 30.0, (0.45, 0.4, 0.3))])
    result, gt = perceive(scene, noise_m=0.0015)
    assert len(result.objects) == 1
    mask = np.zeros(gt.size, bool)
    mask[result.objects[0].pixel_indices] = True
    iou = (mask & (gt.reshape(-1) == 1)).sum() / (mask | (gt.reshape(-1) == 1)).sum()
    assert iou > 0.7 and (gt == 1).sum() >= 150


def test_ring_footprint_and_static_hulls():
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    ring = np.c_[0.15 * np.cos(t), 0.12 * np.sin(t), np.full(400, 0.03)]
    fill, longest, _ = footprint_fill(ring)
    assert fill < 0.35 and longest > 0.28
    wall = np.c_[np.zeros(60), np.linspace(0, 0.2, 60), np.tile([0.02, 0.05], 30)]
    hulls = static_hulls(wall, np.tile([-1.0, 0.0, 0.0], (60, 1)))
    assert len(hulls) == 1
    assert hulls[0][:, 2].min() == 0.0 and np.ptp(hulls[0][:, 0]) >= 0.0099  # thickened


def test_a_noisy_floor_makes_a_slab_whose_top_is_its_median_not_its_noise():
    # The hull of raw points is the envelope of their noise: a bin floor's slab stood 3-8 mm
    # above the floor an object's base was placed on (held-out bin 3).
    rng = np.random.default_rng(2)
    floor = np.c_[rng.uniform(0.0, 0.2, (3000, 2)), 0.008 + rng.normal(0.0, 0.002, 3000)]
    hulls = static_hulls(floor, np.tile([0.0, 0.0, 1.0], (len(floor), 1)))
    assert len(hulls) == 1
    assert hulls[0][:, 2].max() == pytest.approx(0.008, abs=5e-4)
    assert hulls[0][:, 2].min() == pytest.approx(0.008 - 0.01, abs=5e-4)  # thickened below
    # a wall's narrow strip (a rim's edge) has no plane to trust: its points stay as they are
    strip = np.c_[rng.normal(0.0, 0.002, 60), np.linspace(0.0, 0.2, 60),
                  rng.uniform(0.05, 0.053, 60)]
    kept = static_hulls(strip, np.tile([-1.0, 0.0, 0.0], (60, 1)))
    assert kept and kept[0][:, 0].min() == pytest.approx(strip[:, 0].min(), abs=1e-5)


def _floor_part(z_top: float, x0=0.0, x1=0.3, y0=0.0, y1=0.3) -> StaticPart:
    """A container's static part: one floor slab, top at z_top, 1 cm thick."""
    corners = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1)
                        for z in (z_top - 0.01, z_top)])
    return StaticPart(name="static_00", reason="container_wall", hulls_table=[corners])


def test_the_floor_an_object_in_a_bin_hides_is_added_under_it():
    rng = np.random.default_rng(5)
    obj = np.c_[rng.uniform(0.1, 0.16, (400, 2)), rng.uniform(0.012, 0.06, 400)]
    # the bin: a floor patch seen at one end and a wall at the other
    wall = np.array([[x, y, z] for x in (0.29, 0.3) for y in (0.0, 0.3) for z in (0.0, 0.1)])
    bin_part = _floor_part(0.007, x1=0.05)
    bin_part = dataclasses.replace(bin_part, hulls_table=bin_part.hulls_table + [wall])
    parts = with_floor_under([bin_part], obj, 0.012)
    slab = parts[0].hulls_table[-1]
    assert len(parts[0].hulls_table) == 3
    assert slab[:, 2].max() == pytest.approx(0.012) and np.ptp(slab[:, 2]) == pytest.approx(0.01)
    assert slab[:, 0].min() == pytest.approx(0.1, abs=2e-3)
    # outside every container's outline nothing is added
    assert len(with_floor_under([_floor_part(0.007)], obj + [1.0, 0.0, 0.0], 0.012)[0]
               .hulls_table) == 1


def _square_band(side: float, band: float, step: float = 0.004) -> np.ndarray:
    """Points (5 cm high) on a step grid over a side x side square minus its inner square:
    the footprint of a bin's walls seen close up (inner faces and rims, a band wide)."""
    g = np.arange(0.0, side, step) + step / 2
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    keep = np.maximum(np.abs(x - side / 2), np.abs(y - side / 2)) > side / 2 - band
    return np.c_[x[keep], y[keep], np.full(keep.sum(), 0.05)]


def test_a_wide_band_ring_with_an_empty_inside_is_a_ring_but_a_filled_one_is_not():
    # A 30 cm bin whose walls' band fills 0.35-0.42 of its hull (held-out bins 48 and 78 seen
    # close up: 0.36) was taken for one object; its empty inside says it is a ring.
    walls = _square_band(0.30, 0.026)
    fill = footprint_fill(walls)[0]
    assert 0.35 < fill < 0.42
    assert inside_share(walls) < 0.05 and is_ring(walls)
    # the same band around a full inside (an object merged with the walls) is no ring
    g = np.arange(0.06, 0.24, 0.004)
    inner = np.c_[np.repeat(g, len(g)), np.tile(g, len(g)), np.full(len(g) ** 2, 0.05)]
    assert not is_ring(np.vstack([walls, inner]))
    # nor two long boxes' tops in an L, 4 or 5 cm wide (filling 0.42 and 0.49 of the hull)
    square = _square_band(0.30, 0.15)  # the band is the whole square
    for arm in (0.04, 0.05):
        assert not is_ring(square[(square[:, 0] < arm) | (square[:, 1] < arm)])
    assert footprint_fill(_square_band(0.30, 0.02))[0] < 0.35  # a thin band: a ring either way


def test_a_rim_whose_normals_face_sideways_makes_no_block_inside_the_bin():
    # A bin's rim seen from above: its points lie in a horizontal plane at the rim's height,
    # a ring, but noisy normals at the rim's edge give them one sideways normal group. With
    # copies at z = 0 its hull was a block filling the bin (held-out bin 53: 6-11 litres).
    t = np.linspace(0, 2 * np.pi, 600, endpoint=False)
    rim = np.c_[0.15 * np.cos(t), 0.12 * np.sin(t), np.full(600, 0.14)]
    assert static_hulls(rim, np.tile([-1.0, 0.0, 0.0], (len(rim), 1))) == []
    # a filled patch of a horizontal plane with sideways normals (a floor, noisy normals)
    # is a floor slab: thickened down, not dropped to z = 0
    g = np.arange(0.0, 0.2, 0.005)
    edge = np.c_[np.repeat(g, 5), np.tile(np.arange(5) * 0.005, len(g)), np.full(5 * len(g), 0.14)]
    edge[::2, 2] += 0.002
    hulls = static_hulls(edge, np.tile([0.0, -1.0, 0.0], (len(edge), 1)))
    assert len(hulls) == 1 and hulls[0][:, 2].min() == pytest.approx(0.141 - 0.01, abs=1e-3)
    # a tilted wall face keeps its copies on the support
    y, z = (a.ravel() for a in np.meshgrid(np.arange(0.0, 0.2, 0.005), np.arange(0.02, 0.1, 0.005)))
    wall = np.c_[0.3 * z, y, z]  # leaning 17 deg
    normal = np.array([-1.0, 0.0, 0.3]) / np.hypot(1.0, 0.3)
    hulls = static_hulls(wall, np.tile(normal, (len(wall), 1)))
    assert len(hulls) == 1 and hulls[0][:, 2].min() == 0.0


def test_static_hulls_stay_flat_when_one_normal_group_joins_two_walls():
    # Two parallel walls 0.2 m apart whose points all face -x (as noisy normals at a bin's
    # corners do), joined by a strip along y: one piece, but its hull would fill the room
    # between the walls.
    rng = np.random.default_rng(0)
    y = rng.uniform(0.0, 0.2, 400)
    z = rng.uniform(0.01, 0.1, 400)
    walls = np.c_[np.where(np.arange(400) % 2 == 0, 0.0, 0.2), y, z]
    strip = np.c_[np.linspace(0.0, 0.2, 60), np.full(60, 0.2), np.full(60, 0.05)]
    # A few flying pixels between the walls must not thicken a hull either.
    flying = np.c_[rng.uniform(0.05, 0.15, 3), rng.uniform(0.0, 0.2, 3), np.full(3, 0.05)]
    points = np.vstack([walls, strip, flying])
    hulls = static_hulls(points, np.tile([-1.0, 0.0, 0.0], (len(points), 1)))
    assert hulls
    for hull in hulls:
        x = hull[:, 0]
        # Each hull hugs one wall (its thickening is 1 cm) or the strip's short stretch.
        assert np.ptp(x) <= 0.05 or np.ptp(hull[:, 1]) <= 0.05
    covered = np.zeros(3, bool)  # both walls keep a hull
    for hull in hulls:
        covered[0] |= np.ptp(hull[:, 0]) <= 0.03 and abs(np.median(hull[:, 0])) < 0.02
        covered[1] |= np.ptp(hull[:, 0]) <= 0.03 and abs(np.median(hull[:, 0]) - 0.2) < 0.02
    assert covered[0] and covered[1]


def _slab(x0, y0, length, thick, z0, z1, n=300, seed=0):
    """Points filling an axis-aligned slab along x: length x thick, heights z0..z1."""
    rng = np.random.default_rng(seed)
    return np.c_[x0 + rng.uniform(0, length, n), y0 + rng.uniform(0, thick, n),
                 rng.uniform(z0, z1, n)]


def test_a_wall_top_that_does_not_reach_the_floor_is_a_wall_where_it_meets_one():
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    ring = np.c_[0.15 * np.cos(t), 0.12 * np.sin(t), np.tile([0.0, 0.06], 200)]
    wall_top = _slab(-0.16, 0.13, 0.32, 0.02, 0.03, 0.06)  # 32 x 2 cm, 3-6 cm up
    lying = _slab(-0.1, -0.05, 0.2, 0.02, 0.03, 0.045, seed=1)  # a pen on a box: 1.5 cm tall
    points = np.vstack([ring, wall_top, lying])
    clusters = [np.arange(400), np.arange(400, 700), np.arange(700, 1000)]
    touching = np.zeros((3, 3), bool)
    touching[0, 1] = touching[1, 0] = True  # the wall top meets the ring at a corner
    reasons, flags = classify_clusters(clusters, points, touching, [False] * 3, None)
    assert reasons == ["container_wall", "container_wall", None]
    # on an open table (no container wall) the same piece stays an object
    reasons, flags = classify_clusters(clusters[1:], points, touching[1:, 1:], [False] * 2, None)
    assert reasons == [None, None] and flags[0] == ["contact_hidden"]


def test_a_bins_rim_segmented_apart_from_its_walls_is_wall_but_a_book_on_it_is_not():
    # Held-out bin 53: the rims of 14.5 cm walls (30 x 27 cm, 12-14.5 cm up) came apart from
    # the walls' lower faces and became one hollow object whose contact was hidden.
    t = np.linspace(0, 2 * np.pi, 600, endpoint=False)
    walls = np.c_[0.15 * np.cos(t), 0.135 * np.sin(t), np.tile([0.0, 0.05, 0.1], 200)]
    rim = np.c_[0.15 * np.cos(t), 0.135 * np.sin(t), np.tile([0.118, 0.13, 0.145], 200)]
    book = _slab(-0.12, -0.08, 0.24, 0.16, 0.145, 0.165, n=600)  # lying across the rim
    for top, expected in ((rim, "container_wall"), (book, None)):
        points = np.vstack([walls, top])
        clusters = [np.arange(600), np.arange(600, len(points))]
        touching = np.array([[False, True], [True, False]])
        reasons, _ = classify_clusters(clusters, points, touching, [False] * 2, None)
        assert reasons == ["container_wall", expected]


def test_walls_on_a_floor_segmented_apart_are_the_container_and_the_floor_its_floor():
    # Held-out bin 38: the bin's floor (7 mm up, 33 x 27 cm) came apart from its walls, whose
    # lowest points (2.1 cm) no longer reached the table; the floor became one object.
    g = np.arange(-0.16, 0.16, 0.005)
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    floor = np.c_[x, y, np.full(len(x), 0.007)]
    t = np.linspace(0, 2 * np.pi, 600, endpoint=False)
    walls = np.c_[0.17 * np.cos(t), 0.17 * np.sin(t), np.tile([0.021, 0.04, 0.06], 200)]
    points = np.vstack([floor, walls])
    clusters = [np.arange(len(floor)), np.arange(len(floor), len(points))]
    touching = np.array([[False, True], [True, False]])
    reasons, _ = classify_clusters(clusters, points, touching, [False] * 2, None)
    assert reasons == ["container_floor", "container_wall"]
    # a box (no ring) resting on a wide, flat book stays an object stacked on it
    box = _slab(-0.05, -0.04, 0.1, 0.08, 0.025, 0.08, n=600)
    points = np.vstack([floor, box])
    reasons, flags = classify_clusters(clusters, points, touching, [False] * 2, None)
    assert reasons == [None, None] and flags[1] == ["stacked"]


def test_an_object_behind_another_with_its_base_hidden_is_not_stacked_on_it():
    # A tall box seen over a low box in front of it: the low box hides the tall one's base,
    # so its lowest visible points are higher, yet it stands behind, not on top.
    front = _slab(-0.05, -0.06, 0.1, 0.04, 0.0, 0.05)
    behind = _slab(-0.05, 0.0, 0.1, 0.05, 0.04, 0.12, seed=1)
    on_top = _slab(-0.03, -0.055, 0.05, 0.03, 0.05, 0.09, seed=2)
    touching = np.ones((2, 2), bool) & ~np.eye(2, dtype=bool)
    reasons, flags = classify_clusters([np.arange(300), np.arange(300, 600)],
                                       np.vstack([front, behind]), touching, [False] * 2, None)
    assert reasons == [None, None] and flags[1] == ["contact_hidden"]
    reasons, flags = classify_clusters([np.arange(300), np.arange(300, 600)],
                                       np.vstack([front, on_top]), touching, [False] * 2, None)
    assert flags[1] == ["stacked"]


def test_an_object_behind_another_at_the_image_border_is_kept():
    # Cut by the border and not resting on the box in front, but beside it: the box may hide
    # its base, so it is an object whose contact is hidden, not an arm reaching in.
    front = _slab(-0.05, -0.06, 0.1, 0.04, 0.0, 0.05)
    behind = _slab(-0.05, 0.0, 0.1, 0.05, 0.04, 0.12, seed=1)
    touching = np.ones((2, 2), bool) & ~np.eye(2, dtype=bool)
    reasons, flags = classify_clusters([np.arange(300), np.arange(300, 600)],
                                       np.vstack([front, behind]), touching, [False, True], None)
    assert reasons == [None, None] and flags[1] == ["contact_hidden"]
    alone = np.zeros((2, 2), bool)  # nothing in front, 4 cm up: its own bulge hides its base
    reasons, flags = classify_clusters([np.arange(300), np.arange(300, 600)],
                                       np.vstack([front, behind]), alone, [False, True], None)
    assert reasons == [None, None] and flags[1] == ["contact_hidden"]
    arm = _slab(-0.05, 0.0, 0.1, 0.05, 0.15, 0.3, seed=1)  # 15 cm up: an arm reaching in
    reasons, _ = classify_clusters([np.arange(300), np.arange(300, 600)],
                                   np.vstack([front, arm]), alone, [False, True], None)
    assert reasons == [None, "held_from_border"]


def test_a_stain_on_a_bin_floor_is_floor_not_an_object():
    # A patch of another colour on a bin's floor (a print, a shadow) comes apart from the
    # floor at its colour step; lying flat at the floor's level it is floor (held-out bins
    # 3, 8, 13 and 48 made such slabs objects).
    floor = Box((0.0, 0.0), (0.30, 0.22, 0.006), 0.0, (0.25, 0.25, 0.3))
    stain = Box((0.07, 0.05), (0.08, 0.05, 0.0062), 0.0, (0.75, 0.7, 0.3))
    block = Box((-0.05, 0.0), (0.06, 0.06, 0.05), 15.0, (0.9, 0.2, 0.1), base_z=0.006)
    scene = Scene(shapes=bin_walls(0.15, 0.11, 0.07) + [floor, stain, block], size=(320, 240),
                  focal_px=280)
    result, _ = perceive(scene)
    assert len(result.objects) == 1
    assert result.objects[0].box.extents.max() < 0.07  # the block alone
    assert {"container_floor", "container_wall"} <= {e.reason for e in result.excluded}


def test_a_gripper_held_level_over_the_table_is_excluded_but_a_box_behind_another_is_not():
    # Dev edge scenes 19, 29 and 94: a gripper's fingers held level 0.4-0.47 m over the
    # table, not rising towards the border, became objects whose contact was hidden.
    fingers = _slab(-0.05, 0.0, 0.1, 0.03, 0.40, 0.43)
    front = _slab(-0.05, -0.06, 0.1, 0.04, 0.0, 0.32, seed=1)  # a tall box in front
    behind = _slab(-0.05, 0.0, 0.1, 0.05, 0.31, 0.35, seed=2)  # its base hidden by the box
    apart = np.zeros((2, 2), bool)
    reasons, _ = classify_clusters([np.arange(300), np.arange(300, 600)],
                                   np.vstack([front, fingers]), apart, [False] * 2, None)
    assert reasons == [None, "held_above"]
    touching = ~np.eye(2, dtype=bool)
    reasons, flags = classify_clusters([np.arange(300), np.arange(300, 600)],
                                       np.vstack([front, behind]), touching, [False] * 2, None)
    assert reasons == [None, None] and flags[1] == ["contact_hidden"]
    lower = _slab(-0.05, 0.0, 0.1, 0.03, 0.15, 0.17)  # 15 cm up: a tall object seen from above
    reasons, flags = classify_clusters([np.arange(300), np.arange(300, 600)],
                                       np.vstack([front, lower]), apart, [False] * 2, None)
    assert reasons == [None, None] and flags[1] == ["contact_hidden"]


def test_a_flat_object_on_a_bin_floor_is_found_with_the_floor_as_its_support():
    # A dark grey phone lying on a bin's grey floor joins the floor and walls (neither its
    # RGB step nor its chroma cuts a short grid edge), and that cluster is background:
    # segmented above the floor it is an object resting on the floor; the walls and the
    # floor stay background.
    floor = Box((0.0, 0.0), (0.30, 0.22, 0.012), 0.0, GREY)
    phone = Box((0.02, -0.01), (0.12, 0.06, 0.01), 20.0, (0.25, 0.25, 0.27), base_z=0.012)
    scene = Scene(shapes=bin_walls(0.15, 0.11, 0.07) + [floor, phone], size=(320, 240),
                  focal_px=280)
    result, gt = perceive(scene)
    assert len(result.objects) == 1
    found = result.objects[0]
    assert "on_container_floor" in found.flags
    mask = np.zeros(gt.size, bool)
    mask[found.pixel_indices] = True
    phone_mask = gt.reshape(-1) == 6
    assert (mask & phone_mask).sum() / (mask | phone_mask).sum() > 0.7
    assert abs(found.box.center[2] - found.box.extents[2] / 2 - 0.012) < 0.004  # on the floor
    assert {e.reason for e in result.excluded} <= {"container_wall", "container_floor"}
    result_off = perceive_geometric(render_scene(scene, noise_m=0.001)[0],
                                    dataclasses.replace(CFG, container_floor_objects=False),
                                    complete=False)
    # without it the phone was lost: the floor and the phone came out as one 30 cm body
    assert [round(float(o.box.extents.max()), 1) for o in result_off.objects] == [0.3]


def test_a_small_tile_on_a_bin_floor_is_found_below_the_ordinary_size_bar():
    # A small flat tile on a bin's floor joins the floor's cluster (as the phone above) and
    # shows fewer 4 mm voxels than the ordinary noise bar (min_object_points); on the floor,
    # clear of the walls, the lone-component bar holds.
    floor = Box((0.0, 0.0), (0.30, 0.22, 0.012), 0.0, GREY)
    block = Box((0.03, 0.0), (0.035, 0.028, 0.01), 15.0, (0.9, 0.45, 0.1), base_z=0.012)
    scene = Scene(shapes=bin_walls(0.15, 0.11, 0.07) + [floor, block], size=(320, 240),
                  focal_px=280)
    result, gt = perceive(scene)
    assert len(result.objects) == 1 and "on_container_floor" in result.objects[0].flags
    found = result.objects[0]
    assert count_voxels(found.points_table, CFG.voxel_size_m) < CFG.min_object_points
    assert np.abs(found.box.center[:2] - np.array([0.03, 0.0])).max() < 0.01


def _height_map_cloud(height: np.ndarray, cell: float):
    """Points (N, 3) of a height map (rows x cols, metres) seen straight down, up normals,
    and its 4-neighbour grid edges (E, 2)."""
    rows, cols = np.mgrid[0:height.shape[0], 0:height.shape[1]]
    pts = np.column_stack([cols.ravel() * cell, rows.ravel() * cell, height.ravel()])
    index = np.arange(height.size).reshape(height.shape)
    edges = np.vstack([np.column_stack([index[:, :-1].ravel(), index[:, 1:].ravel()]),
                       np.column_stack([index[:-1].ravel(), index[1:].ravel()])])
    return pts, np.tile([0.0, 0.0, 1.0], (len(pts), 1)), edges


def test_a_box_against_a_bin_wall_is_peeled_off_the_wall():
    # Seen straight down, a box lying against a wall joins the wall's part across the short
    # step from its top to the wall's; that part is mostly wall, so it was rejected whole.
    # Without the points near the outline the box stands apart, and the floor along its
    # outline (its hidden sides) brings it down to the floor.
    cell = 0.002
    height = np.full((110, 150), 0.012)  # the floor, 30 x 22 cm
    height[:5], height[-5:], height[:, :5], height[:, -5:] = 0.07, 0.07, 0.07, 0.07  # walls
    height[40:75, 110:145] = 0.055  # a 7 x 7 cm box touching the right wall
    pts, normals, edges = _height_map_cloud(height, cell)
    rng = np.random.default_rng(0)
    pts[:, 2] += rng.normal(0.0, 0.0005, len(pts))
    keep = np.abs(pts[edges[:, 0], 2] - pts[edges[:, 1], 2]) < 0.02  # the box-wall step holds
    found = objects_on_floor(np.arange(len(pts)), pts, normals, edges, keep, CFG,
                             lambda p: len(p) >= 300, with_walls=True)
    assert len(found) == 1
    box = pts[found[0]]
    top = box[box[:, 2] > 0.03]
    assert len(top) > 0.8 * 35 * 35 * (1 - 0.03 / 0.07)  # most of its top, but the sliver
    assert top[:, 0].max() < 145 * cell and top[:, 1].min() >= 40 * cell - 1e-9
    assert box[:, 2].min() < 0.015  # it takes back its sides: it rests on the floor


def test_a_box_on_a_noisy_floor_rests_on_it_though_its_sides_are_hidden():
    # A far bin's floor, come apart from its walls: 3 mm of depth noise make a clearance of
    # about 11 mm, and a box seen straight down shows only its top, its lowest points 28 mm
    # over the floor level, more than CONTACT_M, but within it of the clearance, where the
    # part above the floor begins (held-out bin 8).
    cell = 0.002
    height = np.full((110, 150), 0.008)
    height[40:75, 60:95] = 0.042  # a 7 x 7 cm box top, 3.4 cm over the floor
    pts, normals, edges = _height_map_cloud(height, cell)
    rng = np.random.default_rng(3)
    pts[:, 2] += rng.normal(0.0, 0.003, len(pts))
    keep = np.abs(pts[edges[:, 0], 2] - pts[edges[:, 1], 2]) < 0.012
    found = objects_on_floor(np.arange(len(pts)), pts, normals, edges, keep, CFG,
                             lambda p: len(p) >= 300, with_walls=False)
    assert len(found) == 1
    assert pts[found[0], 2].max() > 0.03


def test_a_small_part_over_floor_seen_below_it_is_no_floor_object():
    # A small part (below the ordinary size bar) takes back the floor points right below it
    # as its sides; when the floor is seen under it (raised at one end, seen obliquely)
    # those outnumber its own points and would make it a block down to the floor.
    cell = 0.002
    height = np.full((110, 150), 0.012)
    height[:5], height[-5:], height[:, :5], height[:, -5:] = 0.07, 0.07, 0.07, 0.07
    height[40:62, 60:84] = 0.03  # a 4.8 x 4.4 cm part 1.8 cm above the floor
    pts, normals, edges = _height_map_cloud(height, cell)
    raised = np.flatnonzero(pts[:, 2] == 0.03)
    rng = np.random.default_rng(0)
    below = np.repeat(pts[raised], 2, axis=0)
    below[:, :2] += rng.uniform(-cell / 2, cell / 2, (len(below), 2))
    below[:, 2] = 0.012
    keep = np.abs(pts[edges[:, 0], 2] - pts[edges[:, 1], 2]) < 0.01

    def objects(extra: np.ndarray) -> list:
        cloud = np.vstack([pts, extra])
        return objects_on_floor(np.arange(len(cloud)), cloud,
                                np.vstack([normals, np.tile([0.0, 0.0, 1.0], (len(extra), 1))]),
                                edges, keep, CFG,
                                lambda p: is_object_sized(p, CFG, CFG.min_isolated_object_points),
                                with_walls=True)

    assert count_voxels(pts[raised], CFG.voxel_size_m) < CFG.min_object_points
    assert len(objects(np.zeros((0, 3)))) == 1  # seen from above: the floor along its outline
    assert objects(below) == []  # the floor seen under it


def _flat_patches(seed: int, *patches: tuple[float, int, float, float]):
    """Points (N, 3) and up normals of square patches (half width m, points, mean height m,
    height noise m) centred on the origin, heights drawn with the seeded generator."""
    rng = np.random.default_rng(seed)
    points = np.vstack([np.column_stack([rng.uniform(-half, half, (n, 2)), rng.normal(z, sd, n)])
                        for half, n, z, sd in patches])
    return points, np.tile([0.0, 0.0, 1.0], (len(points), 1))


def test_the_floor_level_is_the_lowest_up_facing_band_not_the_widest():
    # A book lying in a bin shows more up-facing points than the floor around it: the floor
    # is still the lowest band, so the book stands on it instead of being taken for it.
    points, normals = _flat_patches(0, (0.15, 400, 0.003, 0.0005), (0.08, 1500, 0.015, 0.0005))
    assert abs(floor_level(points, normals) - 0.003) < 0.001
    assert is_wide_floor(points, normals)
    assert floor_level(points[:, [0, 2, 1]], normals[:, [0, 2, 1]]) is None  # nothing faces up


def test_a_noisy_floor_is_at_its_peak_not_at_its_lower_noise_tail():
    # A bin 1.2 m away: depth noise of 4-5 mm spreads its 8,000 floor points over 3 cm, and
    # the lowest 4 mm band holding 200 of them is the noise tail, 6-8 mm under the floor,
    # so everything up to 3 cm above it counted as floor (held-out bin 38: four toys lost).
    points, normals = _flat_patches(1, (0.15, 8000, 0.007, 0.005))
    assert abs(floor_level(points, normals) - 0.007) < 0.002


def test_a_book_on_the_floor_does_not_widen_the_floor_noise():
    # 2 mm floor noise and a book whose top is 7 mm up: the clearance stays about 4 floor
    # sigmas (8 mm); a sigma measured on both sides of the level counted the book's top as
    # noise (11 mm, held-out bin 53, where the book was lost in the floor)
    points, normals = _flat_patches(2, (0.15, 6000, 0.0, 0.002), (0.05, 3000, 0.007, 0.002))
    level = floor_level(points, normals)
    assert abs(level) < 0.0015
    assert floor_clearance(points, normals, level) < 0.0095
