"""trim_overlaps: deep overlaps of completed hulls are cut away at the contact, poses kept."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from real2sim.config import SceneConfig
from real2sim.sim.overlap import resolve_overlaps
from real2sim.sim.shrink import FLAG_PRIMITIVE_SHRUNK
from real2sim.sim.trim import (FLAG_PRIMITIVE_BLOCKED, FLAG_TRIMMED, MIN_SEEN_INSIDE,
                              TRIM_MIN_DEPTH_M, cut_hull, seen_offset, trim_overlaps)
from real2sim.types import StaticPart

from sim_scenes import example_scene, object_from_mesh
from test_overlap import _box, _deepest_penetration, _pose

CFG = SceneConfig()


def _wall(x: float) -> StaticPart:
    """A 2 cm thick wall standing on the table whose face is at x, beyond it along +x."""
    corners = trimesh.creation.box((0.02, 0.3, 0.2)).vertices + [x + 0.01, 0.0, 0.1]
    return StaticPart(name="static_00", reason="container_wall", hulls_table=[corners])


def test_cut_hull_keeps_the_negative_side_and_drops_slivers():
    cube = trimesh.creation.box((0.1, 0.1, 0.1)).vertices
    kept = cut_hull(cube, np.array([1.0, 0.0, 0.0]), np.array([0.02, 0.0, 0.0]))
    assert kept[:, 0].max() == pytest.approx(0.02)
    assert kept[:, 0].min() == pytest.approx(-0.05)
    assert trimesh.convex.convex_hull(kept).volume == pytest.approx(0.07 * 0.01, rel=1e-6)
    assert cut_hull(cube, np.array([1.0, 0.0, 0.0]), np.array([-0.05 + 1e-7, 0.0, 0.0])) is None


def test_an_oblique_cut_of_a_random_hull_is_the_sliced_and_capped_polytope():
    # Reference: trimesh's plane slice with a cap, which the cut replaced (6x slower).
    rng = np.random.default_rng(3)
    for _ in range(5):
        points = rng.normal(scale=0.03, size=(40, 3))
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        point = rng.normal(scale=0.01, size=3)
        kept = cut_hull(points, normal, point)
        reference = trimesh.intersections.slice_mesh_plane(
            trimesh.convex.convex_hull(points), -normal, point, cap=True)
        assert np.all((kept - point) @ normal <= 1e-5)  # the snap grid is 10 um
        assert trimesh.convex.convex_hull(kept).volume == pytest.approx(reference.volume,
                                                                        rel=1e-3)


def test_deeply_overlapping_boxes_are_cut_apart_in_place():
    table = example_scene()[0]
    objects = [_box("object_00", (0.06, 0.06, 0.06), _pose(0.0, 0.0, 0.03)),
               _box("object_01", (0.06, 0.06, 0.06), _pose(0.045, 0.01, 0.03, yaw=0.3))]
    assert _deepest_penetration(objects) > 0.01
    trimmed, statics = trim_overlaps(objects, table, CFG)
    assert statics == []
    assert _deepest_penetration(trimmed) <= TRIM_MIN_DEPTH_M
    for before, after in zip(objects, trimmed):
        assert np.array_equal(before.table_from_body, after.table_from_body)  # nothing moved
        assert FLAG_TRIMMED in after.flags
        assert after.geometry.mass.mass < before.geometry.mass.mass
        # Mass still comes from the collision geometry actually written, at the same density.
        volume = sum(p.volume for p in after.geometry.collision_parts)
        assert after.geometry.mass.mass == pytest.approx(500.0 * volume, rel=1e-6)
    # Pushing the cut boxes apart (what is left of the overlap) moves them by millimetres.
    placed = resolve_overlaps(trimmed, table, CFG)
    assert max(np.linalg.norm(o.overlap_shift_table) for o in placed) <= TRIM_MIN_DEPTH_M + 1e-3


def test_shallow_overlap_is_left_to_overlap_resolution():
    table = example_scene()[0]
    objects = [_box("object_00", (0.06, 0.06, 0.06), _pose(0.0, 0.0, 0.03)),
               _box("object_01", (0.06, 0.06, 0.06), _pose(0.0595, 0.0, 0.03))]
    trimmed, _ = trim_overlaps(objects, table, CFG)
    assert all(FLAG_TRIMMED not in o.flags for o in trimmed)
    assert [o.geometry.mass.mass for o in trimmed] == [o.geometry.mass.mass for o in objects]


def test_a_static_wall_gives_up_the_room_an_object_takes():
    table = example_scene()[0]
    box = _box("object_00", (0.06, 0.06, 0.06), _pose(0.0, 0.0, 0.03))
    wall = _wall(0.02)  # 1 cm into the box
    trimmed, statics = trim_overlaps([box], table, CFG, [wall])
    assert np.array_equal(trimmed[0].table_from_body, box.table_from_body)
    # Both gave up half the overlap: the cut is at MuJoCo's contact point, midway.
    assert np.asarray(statics[0].hulls_table[0])[:, 0].min() == pytest.approx(0.025, abs=1e-3)
    box_x = trimmed[0].collision_vertices_table()[:, 0].max()
    assert box_x == pytest.approx(0.025, abs=1e-3)


def _top_face_points(x0: float, x1: float, z: float) -> np.ndarray:
    """A grid of observed points on a box's top face, x in [x0, x1], |y| <= 2 cm."""
    xs, ys = np.meshgrid(np.linspace(x0, x1, 25), np.linspace(-0.02, 0.02, 9))
    return np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)])


def test_a_completion_grown_into_a_seen_neighbour_gives_up_the_whole_overlap():
    table = example_scene()[0]
    seen = _box("object_00", (0.06, 0.06, 0.06), _pose(0.0, 0.0, 0.03))  # x in [-3, 3] cm
    grown = _box("object_01", (0.06, 0.06, 0.06), _pose(0.05, 0.0, 0.03))  # x in [2, 8] cm
    points = [_top_face_points(-0.03, 0.03, 0.0595), _top_face_points(0.035, 0.08, 0.0595)]
    midway, _ = trim_overlaps([seen, grown], table, CFG)
    trimmed, _ = trim_overlaps([seen, grown], table, CFG, points_table=points)
    # Without observed points both give up half; with them the seen box keeps its top face.
    assert midway[0].collision_vertices_table()[:, 0].max() == pytest.approx(0.025, abs=1e-3)
    assert trimmed[0].collision_vertices_table()[:, 0].max() == pytest.approx(0.03, abs=1e-3)
    assert trimmed[1].collision_vertices_table()[:, 0].min() == pytest.approx(0.03, abs=1e-3)
    assert trimmed[0].geometry.mass.mass == pytest.approx(seen.geometry.mass.mass, rel=2e-2)
    assert _deepest_penetration(trimmed) <= TRIM_MIN_DEPTH_M


def test_the_cut_moves_only_for_enough_seen_points_and_never_past_the_overlap():
    few = np.full(MIN_SEEN_INSIDE - 1, 0.004)
    many = np.full(MIN_SEEN_INSIDE, 0.004)
    assert seen_offset(few, np.zeros(0), 0.01) == 0.0  # noise at the contact
    assert seen_offset(many, np.zeros(0), 0.01) == pytest.approx(0.004)
    assert seen_offset(many + 0.01, np.zeros(0), 0.01) == pytest.approx(0.005)  # overlap's end
    assert seen_offset(np.zeros(0), -many, 0.01) == pytest.approx(-0.004)
    assert seen_offset(many, -many, 0.01) == 0.0  # both ask for the same room: midway


def test_a_hull_gives_up_the_whole_overlap_with_a_primitive_which_is_never_cut():
    from dataclasses import replace

    from real2sim.types import CollisionPrimitive

    table = example_scene()[0]
    a = _box("object_00", (0.06, 0.06, 0.06), _pose(0.0, 0.0, 0.03))  # x in [-3, 3] cm
    primitive = CollisionPrimitive(kind="box", size=np.full(3, 0.03), pos_body=np.zeros(3),
                                   rotation_body=np.eye(3), rms_m=0.0, observed_median_m=0.0,
                                   volume_error=0.0, accepted=True)
    a = replace(a, geometry=replace(a.geometry, primitive=primitive))
    b = _box("object_01", (0.06, 0.06, 0.06), _pose(0.045, 0.0, 0.03))  # x in [1.5, 7.5] cm
    for first, second in ((a, b), (b, a)):  # either geom order of MuJoCo's contact
        trimmed = {o.name: o for o in trim_overlaps([first, second], table, CFG)[0]}
        # A primitive fits its observed points: it is not cut, and the hull it overlaps is
        # cut where the primitive ends, so nothing is left to push apart.
        assert trimmed["object_00"].geometry == a.geometry
        cut = trimmed["object_01"]
        assert cut.collision_vertices_table()[:, 0].min() == pytest.approx(0.03, abs=1e-3)
        assert cut.geometry.mass.mass == pytest.approx(500.0 * 0.045 * 0.06 * 0.06, rel=2e-2)
        assert np.array_equal(cut.table_from_body, b.table_from_body)
        placed = resolve_overlaps(list(trimmed.values()), table, CFG)
        assert max(np.linalg.norm(o.overlap_shift_table) for o in placed) <= 1.5e-3


def _with_box_primitive(obj, rms_m: float):
    from dataclasses import replace

    from real2sim.types import CollisionPrimitive

    primitive = CollisionPrimitive(kind="box", size=np.full(3, 0.03), pos_body=np.zeros(3),
                                   rotation_body=np.eye(3), rms_m=rms_m, observed_median_m=0.0,
                                   volume_error=0.0, accepted=True)
    return replace(obj, geometry=replace(obj.geometry, primitive=primitive))


def test_of_two_overlapping_primitives_the_worse_fit_gives_up_the_overlap():
    table = example_scene()[0]
    good = _with_box_primitive(_box("object_00", (0.06, 0.06, 0.06), _pose(0.0, 0.0, 0.03)),
                               0.001)
    worse = _with_box_primitive(_box("object_01", (0.06, 0.06, 0.06), _pose(0.045, 0.0, 0.03)),
                                0.003)
    trimmed = {o.name: o for o in trim_overlaps([good, worse], table, CFG)[0]}
    assert trimmed["object_00"].geometry == good.geometry
    shrunk = trimmed["object_01"]  # 1.5 cm of its 6 cm: within the bound, still a box
    assert shrunk.geometry.primitive.kind == "box" and FLAG_PRIMITIVE_SHRUNK in shrunk.flags
    assert shrunk.collision_vertices_table()[:, 0].min() == pytest.approx(0.03, abs=5e-4)
    assert shrunk.collision_vertices_table()[:, 0].max() == pytest.approx(0.075, abs=1e-6)
    assert shrunk.geometry.mass.mass == pytest.approx(500.0 * 0.045 * 0.06 * 0.06, rel=2e-2)
    assert np.array_equal(shrunk.table_from_body, worse.table_from_body)
    placed = resolve_overlaps(list(trimmed.values()), table, CFG)
    assert max(np.linalg.norm(o.overlap_shift_table) for o in placed) <= 1.5e-3


def test_a_primitive_too_deep_in_another_becomes_a_hull_and_is_cut():
    table = example_scene()[0]
    good = _with_box_primitive(_box("object_00", (0.06, 0.06, 0.06), _pose(0.0, 0.0, 0.03)),
                               0.001)
    worse = _with_box_primitive(_box("object_01", (0.06, 0.06, 0.06), _pose(0.035, 0.0, 0.03)),
                                0.003)  # 2.5 cm of its 6 cm: more than the shrink may take
    trimmed = {o.name: o for o in trim_overlaps([good, worse], table, CFG)[0]}
    assert trimmed["object_00"].geometry == good.geometry
    hull = trimmed["object_01"]
    assert hull.geometry.primitive is None and FLAG_PRIMITIVE_BLOCKED in hull.flags
    assert hull.collision_vertices_table()[:, 0].min() == pytest.approx(0.03, abs=1e-3)
    assert hull.geometry.mass.mass == pytest.approx(500.0 * 0.035 * 0.06 * 0.06, rel=2e-2)


def test_a_primitive_in_a_static_wall_gives_up_the_overlap_and_the_wall_stays():
    table = example_scene()[0]
    box = _with_box_primitive(_box("object_00", (0.06, 0.06, 0.06), _pose(0.0, 0.0, 0.03)),
                              0.001)
    wall = _wall(0.02)  # 1 cm into the box
    trimmed, statics = trim_overlaps([box], table, CFG, [wall])
    assert trimmed[0].geometry.primitive.kind == "box"
    assert FLAG_PRIMITIVE_SHRUNK in trimmed[0].flags
    assert np.array_equal(trimmed[0].table_from_body, box.table_from_body)
    assert trimmed[0].collision_vertices_table()[:, 0].max() == pytest.approx(0.02, abs=5e-4)
    assert np.array_equal(statics[0].hulls_table[0], wall.hulls_table[0])


def test_a_primitive_whose_seen_side_is_in_the_wall_becomes_a_hull_cut_midway():
    table = example_scene()[0]
    box = _with_box_primitive(_box("object_00", (0.06, 0.06, 0.06), _pose(0.0, 0.0, 0.03)),
                              0.001)
    # the camera saw the box's +x face: shrinking it back would leave those points outside
    seen = np.c_[np.full(200, 0.03), np.random.default_rng(0).uniform(-0.03, 0.03, (200, 2))
                 + [0.0, 0.03]]
    trimmed, statics = trim_overlaps([box], table, CFG, [_wall(0.02)], points_table=[seen])
    assert trimmed[0].geometry.primitive is None
    assert FLAG_PRIMITIVE_BLOCKED in trimmed[0].flags
    assert trimmed[0].collision_vertices_table()[:, 0].max() == pytest.approx(0.025, abs=1e-3)
    assert np.asarray(statics[0].hulls_table[0])[:, 0].min() == pytest.approx(0.025, abs=1e-3)


def test_a_book_under_a_box_grown_down_through_it_loses_only_the_column_under_the_box():
    # A box on a book whose completion reached the table through the book: a cut through
    # the book's whole hull left 0.8 mm of its 12 mm (held-out stack 7). Cut across the box
    # only, the book keeps all but the column under the box, and nothing overlaps deeply.
    table = example_scene()[0]
    book = _box("object_00", (0.22, 0.11, 0.012), _pose(0.0, 0.0, 0.006))
    box = _with_box_primitive(_box("object_01", (0.06, 0.06, 0.06), _pose(0.05, 0.0, 0.03)),
                              rms_m=0.0)
    trimmed = {o.name: o for o in trim_overlaps([book, box], table, CFG)[0]}
    cut = trimmed["object_00"]
    volume = sum(p.volume for p in cut.geometry.collision_parts)
    column = 0.06 * 0.06 * 0.012
    assert volume == pytest.approx(0.22 * 0.11 * 0.012 - column, rel=0.1)
    assert cut.collision_vertices_table()[:, 2].max() == pytest.approx(0.012, abs=1e-4)
    assert cut.geometry.mass.mass == pytest.approx(500.0 * volume, rel=1e-6)
    assert trimmed["object_01"].geometry == box.geometry
    assert _deepest_penetration(list(trimmed.values())) <= TRIM_MIN_DEPTH_M
