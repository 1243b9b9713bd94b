"""resolve_overlaps: no interpenetration above tolerance with the table or between objects."""
from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
import trimesh

from real2sim.config import SceneConfig
from real2sim.sim.overlap import lift_out_of_table, resolve_overlaps
from real2sim.sim.trim import trim_overlaps
from real2sim.sim.spec import build_spec, compile_spec

from sim_scenes import example_scene, object_from_mesh

CFG = SceneConfig()


def _pose(x, y, z, yaw=0.0):
    pose = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])
    pose[:3, 3] = [x, y, z]
    return pose


def _box(name, size, pose):
    return object_from_mesh(name, trimesh.creation.box(size), pose, 500.0, (0.5, 0.5, 0.5, 1.0))


def _deepest_penetration(objects) -> float:
    """Deepest contact (m, >= 0) in the full scene, measured by MuJoCo."""
    table, _, intrinsics, cam = example_scene()
    model = compile_spec(build_spec(table, objects, intrinsics, cam, CFG))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return max([0.0] + [-float(d) for d in data.contact.dist[:data.ncon]])


def test_interpenetrating_boxes_are_pushed_apart():
    table = example_scene()[0]
    objects = [_box("object_00", (0.06, 0.06, 0.06), _pose(0.0, 0.0, 0.03)),
               _box("object_01", (0.06, 0.06, 0.06), _pose(0.05, 0.01, 0.03, yaw=0.3))]
    assert _deepest_penetration(objects) > 0.005
    placed = resolve_overlaps(objects, table, CFG)
    assert _deepest_penetration(placed) < CFG.overlap_tolerance_m
    assert all("pushed_apart" in obj.flags for obj in placed)
    # Moves are horizontal and opposite; nothing lifted off the table.
    shift_a, shift_b = placed[0].overlap_shift_table, placed[1].overlap_shift_table
    assert abs(shift_a[2]) < 1e-9 and abs(shift_b[2]) < 1e-9
    assert np.dot(shift_a, shift_b) < 0
    assert shift_b[0] > 0 > shift_a[0]
    # The move is small: about the 2-3 cm overlap, not a jump across the table.
    assert np.linalg.norm(shift_b - shift_a) < 0.05


def test_box_sunk_into_table_is_lifted():
    table = example_scene()[0]
    objects = [_box("object_00", (0.05, 0.05, 0.05), _pose(0.0, 0.0, 0.025 - 0.012, yaw=0.5))]
    placed = resolve_overlaps(objects, table, CFG)
    assert placed[0].overlap_shift_table[2] == pytest.approx(0.012, abs=CFG.overlap_tolerance_m)
    assert placed[0].flags == ["lifted_out_of_table"]
    assert _deepest_penetration(placed) < CFG.overlap_tolerance_m


def test_stacked_boxes_lift_the_upper_one():
    table = example_scene()[0]
    objects = [_box("object_00", (0.08, 0.08, 0.04), _pose(0.0, 0.0, 0.02)),
               _box("object_01", (0.04, 0.04, 0.04), _pose(0.0, 0.0, 0.055))]  # 5 mm into it
    placed = resolve_overlaps(objects, table, CFG)
    assert _deepest_penetration(placed) < CFG.overlap_tolerance_m
    np.testing.assert_allclose(placed[0].overlap_shift_table, 0.0, atol=1e-9)
    assert placed[1].overlap_shift_table[2] == pytest.approx(0.005, abs=CFG.overlap_tolerance_m)
    np.testing.assert_allclose(placed[1].overlap_shift_table[:2], 0.0, atol=1e-9)


def test_objects_standing_on_the_table_are_separated_sideways_not_stacked():
    # A low box overlapping a tall one: both stand on the table, so lifting the tall one (the
    # contact normal looks vertical at the low box's top) would leave it in mid-air.
    table = example_scene()[0]
    objects = [_box("object_00", (0.10, 0.10, 0.03), _pose(0.0, 0.0, 0.015)),
               _box("object_01", (0.06, 0.06, 0.12), _pose(0.07, 0.0, 0.06))]
    assert _deepest_penetration(objects) > 0.005
    placed = resolve_overlaps(objects, table, CFG)
    assert _deepest_penetration(placed) < CFG.overlap_tolerance_m
    for obj in placed:
        assert abs(obj.overlap_shift_table[2]) < 1e-9
        assert "overlap_unresolved" not in obj.flags


def test_resting_scene_is_unchanged_and_resolution_is_deterministic():
    table, objects, _, _ = example_scene()
    placed = resolve_overlaps(objects, table, CFG)
    for before, after in zip(objects, placed):
        np.testing.assert_array_equal(before.table_from_body, after.table_from_body)
        assert after.flags == []
    crowded = [_box(f"object_{i:02d}", (0.05, 0.05, 0.05), _pose(0.02 * i, 0.01 * i, 0.02))
               for i in range(3)]
    first = resolve_overlaps(crowded, table, CFG)
    second = resolve_overlaps(crowded, table, CFG)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a.table_from_body, b.table_from_body)
    assert _deepest_penetration(first) < CFG.overlap_tolerance_m


def test_inputs_are_not_modified():
    table = example_scene()[0]
    obj = _box("object_00", (0.05, 0.05, 0.05), _pose(0.0, 0.0, 0.0))
    before = obj.table_from_body.copy()
    resolve_overlaps([obj], table, CFG)
    np.testing.assert_array_equal(obj.table_from_body, before)
    assert obj.flags == [] and not obj.overlap_shift_table.any()
    assert dataclasses.is_dataclass(obj)


def test_object_pressed_up_into_one_resting_on_it_is_lifted_not_slid():
    # A box sunk 1.5 mm into the table; a second object rests on it, with a leg that reaches
    # down to 5 mm above the table beside it (a completion that hangs down). Lifting the box
    # out of the table presses it into the object above; resolved after the lift, that overlap
    # pushed the upper object 45 mm sideways along its support. Trimmed after the lift, the
    # upper object stays.
    table = example_scene()[0]
    lower = _box("object_00", (0.1, 0.08, 0.04), _pose(0.0, 0.0, 0.02 - 0.0015))
    top = trimesh.creation.box((0.08, 0.06, 0.02))
    top.apply_translation([0.0, 0.0, 0.01])
    leg = trimesh.creation.box((0.01, 0.01, 0.035))
    leg.apply_translation([0.06, 0.0, -0.0175 + 0.0001])
    upper_mesh = trimesh.util.concatenate([top, leg])
    upper = object_from_mesh("object_01", upper_mesh, _pose(0.0, 0.0, 0.0385), 500.0,
                             (0.5, 0.5, 0.5, 1.0), collision_parts=[top.convex_hull,
                                                                    leg.convex_hull])
    # As the pipeline does: lift out of the table, trim what overlaps, then resolve.
    lifted, _ = trim_overlaps(lift_out_of_table([lower, upper], CFG), table, CFG)
    placed = resolve_overlaps(lifted, table, CFG)
    assert placed[0].overlap_shift_table[2] == pytest.approx(0.0015, abs=CFG.overlap_tolerance_m)
    shift = placed[1].overlap_shift_table
    assert np.linalg.norm(shift) < 1e-4  # the upper object stays where the photo shows it
    assert _deepest_penetration(placed) < CFG.overlap_tolerance_m
