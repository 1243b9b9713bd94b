"""drop_unsupported: an object that nothing holds from below is lowered onto what is under it."""
from __future__ import annotations

import numpy as np
import pytest

from real2sim.config import SceneConfig
from real2sim.sim.drop import (DROP_STEP_M, FLAG_DROPPED, FLAG_UNSUPPORTED, MAX_DROP_M,
                               drop_unsupported, needs_drop)
from real2sim.sim.support import infer_supports

from sim_scenes import example_scene
from test_overlap import _box, _pose

CFG = SceneConfig()


def _dropped(objects):
    table = example_scene()[0]
    placed = infer_supports(objects, table, CFG)
    out, moved = drop_unsupported(placed, table, CFG)
    return infer_supports(out, table, CFG), moved


def test_a_box_hovering_over_a_box_is_lowered_onto_it():
    lower = _box("object_00", (0.08, 0.08, 0.04), _pose(0.0, 0.0, 0.02))
    upper = _box("object_01", (0.05, 0.05, 0.05), _pose(0.01, 0.0, 0.04 + 0.012 + 0.025))
    placed, moved = _dropped([lower, upper])
    assert moved
    assert placed[1].support == ["object_00"]
    assert FLAG_DROPPED in placed[1].flags
    bottom = placed[1].collision_vertices_table()[:, 2].min()
    assert bottom == pytest.approx(0.04, abs=DROP_STEP_M + 1e-9)
    assert placed[1].overlap_shift_table[2] == pytest.approx(bottom - 0.052, abs=1e-9)
    assert np.array_equal(placed[0].table_from_body, lower.table_from_body)


def test_a_gap_beyond_the_bound_is_flagged_not_closed():
    box = _box("object_00", (0.05, 0.05, 0.05), _pose(0.0, 0.0, 0.025 + MAX_DROP_M + 0.02))
    placed, moved = _dropped([box])
    assert not moved
    assert FLAG_UNSUPPORTED in placed[0].flags
    assert np.array_equal(placed[0].table_from_body, box.table_from_body)


def test_objects_resting_on_the_table_or_each_other_are_not_moved():
    objects = [_box("object_00", (0.08, 0.08, 0.04), _pose(0.0, 0.0, 0.02)),
               _box("object_01", (0.05, 0.05, 0.05), _pose(0.0, 0.0, 0.0651))]
    placed = infer_supports(objects, example_scene()[0], CFG)
    assert not any(needs_drop(o) for o in placed)
    out, moved = _dropped(objects)
    assert not moved
    assert [o.table_from_body.tolist() for o in out] == [o.table_from_body.tolist()
                                                          for o in objects]
