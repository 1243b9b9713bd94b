"""shrink_primitive: a primitive gives up an overlap by moving its nearest face back, within
bounds, its kind, pose and seen side kept."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import trimesh

from real2sim.config import CollisionConfig
from real2sim.geometry.primitives import primitive_mass_properties, primitive_mesh
from real2sim.sim.shrink import FLAG_PRIMITIVE_SHRUNK, MAX_SHRINK_SHARE, shrink_primitive
from real2sim.types import CollisionPrimitive

from sim_scenes import object_from_mesh
from test_overlap import _pose

BARS = CollisionConfig()


def _with_primitive(kind: str, size, rotation=np.eye(3), yaw=0.0):
    obj = object_from_mesh("object_00", trimesh.creation.box((0.06, 0.06, 0.06)),
                           _pose(0.1, 0.0, 0.05, yaw=yaw), 500.0, (0.5, 0.5, 0.5, 1.0))
    primitive = CollisionPrimitive(kind=kind, size=np.asarray(size, float), pos_body=np.zeros(3),
                                   rotation_body=np.asarray(rotation, float), rms_m=0.001,
                                   volume_error=0.0, accepted=True)
    return replace(obj, geometry=replace(obj.geometry, primitive=primitive,
                                         collision_parts=[primitive_mesh(primitive)],
                                         mass=primitive_mass_properties(primitive, 500.0)))


def _extent(obj, direction) -> tuple[float, float]:
    """(min, max) of the primitive's collision vertices along a table-frame direction."""
    along = obj.collision_vertices_table() @ np.asarray(direction, float)
    return float(along.min()), float(along.max())


def test_a_box_moves_the_face_it_overlaps_with_back_and_keeps_the_opposite_face():
    box = _with_primitive("box", (0.03, 0.02, 0.05), yaw=0.2)
    out = np.array([math.cos(0.2), math.sin(0.2), 0.0])  # the box's +x face, table frame
    shrunk = shrink_primitive(box, out, 0.006, None, BARS)
    assert shrunk.geometry.primitive.kind == "box" and FLAG_PRIMITIVE_SHRUNK in shrunk.flags
    before, after = _extent(box, out), _extent(shrunk, out)
    assert after[0] == pytest.approx(before[0], abs=1e-6)
    assert after[1] == pytest.approx(before[1] - 0.006, abs=3e-4)
    assert np.array_equal(shrunk.table_from_body, box.table_from_body)
    assert shrunk.geometry.mass.mass == pytest.approx(500.0 * 0.054 * 0.04 * 0.1, rel=1e-2)
    assert shrunk.geometry.mass.com[0] == pytest.approx(-0.003, abs=2e-4)  # body frame


def test_a_cylinder_shrinks_its_height_along_its_axis_and_its_radius_across_it():
    cylinder = _with_primitive("cylinder", (0.03, 0.05, 0.0))
    shorter = shrink_primitive(cylinder, np.array([0.0, 0.0, -1.0]), 0.004, None, BARS)
    assert shorter.geometry.primitive.size[0] == pytest.approx(0.03)
    assert _extent(shorter, [0, 0, 1])[0] == pytest.approx(_extent(cylinder, [0, 0, 1])[0] + 0.004,
                                                           abs=3e-4)
    assert _extent(shorter, [0, 0, 1])[1] == pytest.approx(_extent(cylinder, [0, 0, 1])[1])
    narrower = shrink_primitive(cylinder, np.array([0.0, 1.0, 0.0]), 0.004, None, BARS)
    assert narrower.geometry.primitive.size[1] == pytest.approx(0.05)
    assert narrower.geometry.primitive.size[0] == pytest.approx(0.03 - 0.0021, abs=1e-5)
    assert _extent(narrower, [0, 1, 0])[1] == pytest.approx(_extent(cylinder, [0, 1, 0])[1] - 0.004,
                                                            abs=3e-4)


def test_a_slanted_overlap_or_one_too_deep_is_refused():
    box = _with_primitive("box", (0.03, 0.03, 0.03))
    slanted = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)  # 45 degrees from both faces
    assert shrink_primitive(box, slanted, 0.002, None, BARS) is None
    too_deep = 2 * 0.03 * MAX_SHRINK_SHARE + 0.001
    assert shrink_primitive(box, np.array([1.0, 0.0, 0.0]), too_deep, None, BARS) is None
    cylinder = _with_primitive("cylinder", (0.03, 0.05, 0.0))
    halfway = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)  # neither along the axis nor across
    assert shrink_primitive(cylinder, halfway, 0.002, None, BARS) is None


def test_shrinks_add_up_against_one_bound():
    box = _with_primitive("box", (0.03, 0.03, 0.03))
    fitted = replace(box, geometry=replace(box.geometry,
                                           primitive_fit=box.geometry.primitive))
    step = 0.01  # three steps of 1 cm: 3 cm of a 6 cm box is past the 30 % bound
    once = shrink_primitive(fitted, np.array([1.0, 0.0, 0.0]), step, None, BARS)
    assert once is not None
    assert shrink_primitive(once, np.array([1.0, 0.0, 0.0]), step, None, BARS) is None


def test_a_shrink_that_leaves_the_seen_points_outside_is_refused():
    box = _with_primitive("box", (0.03, 0.03, 0.03))
    rng = np.random.default_rng(1)
    seen_top = np.c_[rng.uniform(0.08, 0.12, (300, 2)) - [0.0, 0.1], np.full(300, 0.08)]
    assert shrink_primitive(box, np.array([0.0, 0.0, 1.0]), 0.005, seen_top, BARS) is None
    # the bottom was not seen: giving it up keeps the seen top where it is
    assert shrink_primitive(box, np.array([0.0, 0.0, -1.0]), 0.005, seen_top, BARS) is not None
