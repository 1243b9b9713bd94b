"""Stable by construction: support graph, footprint bases, and the scenes issue 13 names (a box
leaning on a mug, a box on a box, a cylinder lying on its side, a drill-like narrow base)."""
from __future__ import annotations

import dataclasses
import functools
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from real2sim.config import CollisionConfig, SceneConfig, ValidationConfig
from real2sim.geometry.primitives import fit_primitive, primitive_mass_properties, primitive_mesh
from real2sim.sim.placement import prepare_contacts
from real2sim.sim.overlap import add_static_collision, resolve_overlaps
from real2sim.sim.spec import add_object_body, add_table, build_spec, new_scene_spec
from real2sim.sim.stability import check_stability
from real2sim.sim.support import (FLAG_FOOTPRINT_EXTENDED, add_footprint_bases, infer_supports,
                                  support_order)
from real2sim.sim.write import place_and_write_scene, write_scene

from sim_scenes import example_scene, object_from_mesh

CFG = ValidationConfig(seconds=1.0)
RGBA = (0.5, 0.5, 0.5, 1.0)


def _pose(x=0.0, y=0.0, z=0.0, about_y_rad=0.0, about_own_z_rad=0.0) -> np.ndarray:
    """Translation, then a turn about the table y, then one about the body's own z."""
    pose = (trimesh.transformations.rotation_matrix(about_y_rad, [0, 1, 0])
            @ trimesh.transformations.rotation_matrix(about_own_z_rad, [0, 0, 1]))
    pose[:3, 3] = [x, y, z]
    return pose


def _build(tmp_path, objects, points=None):
    """Place, prepare contacts (supports, drops, bases, pads), write and validate, as the
    pipeline does."""
    table, _, intrinsics, cam = example_scene()
    points = points or [np.zeros((0, 3))] * len(objects)
    prepare = functools.partial(prepare_contacts, table=table, cfg=SceneConfig(), statics=(),
                                points_table=points)
    xml, placed = place_and_write_scene(table, objects, intrinsics, cam, SceneConfig(), tmp_path,
                                        prepare=prepare)
    return check_stability(xml, CFG), placed


def test_box_on_box_stays_stacked_and_the_graph_says_so(tmp_path):
    # The upper box comes first in scene order: the order below comes from the graph.
    upper = object_from_mesh("object_00", trimesh.creation.box((0.06, 0.05, 0.05)),
                             _pose(0.01, 0.0, 0.0655), 500.0, RGBA)
    lower = object_from_mesh("object_01", trimesh.creation.box((0.1, 0.08, 0.04)),
                             _pose(z=0.02), 500.0, RGBA)
    report, placed = _build(tmp_path, [upper, lower])
    assert report.passed, report
    assert [o.support for o in placed] == [["object_01"], ["table"]]
    assert support_order(placed) == ["object_01", "object_00"]


def test_long_box_on_a_box_whose_top_was_seen_too_small_stays_stacked(tmp_path):
    # The upper box hid the lower one's top: its completion is 4 cm narrower than the box the
    # upper one lies on, and the upper's centre of mass is over air. A support pad holds it.
    upper = object_from_mesh("object_00", trimesh.creation.box((0.175, 0.09, 0.04)),
                             _pose(-0.045, 0.0, 0.0605), 500.0, RGBA)
    lower = object_from_mesh("object_01", trimesh.creation.box((0.05, 0.08, 0.04)),
                             _pose(z=0.02), 500.0, RGBA)
    report, placed = _build(tmp_path, [upper, lower])
    assert report.passed, report
    assert len(placed[1].pads) == 1 and "support_pad" in placed[1].flags
    assert placed[0].pads == [] and placed[1].geometry.mass == lower.geometry.mass
    # The pad lies under the upper box: its top at the upper box's bottom, its outline
    # reaching the upper box's centre of mass.
    pad_table = placed[1].collision_vertices_table()[-len(placed[1].pads[0].vertices):]
    assert pad_table[:, 2].max() == pytest.approx(placed[0].collision_vertices_table()[:, 2].min(),
                                                  abs=1e-6)
    assert pad_table[:, 0].min() < placed[0].table_from_body[0, 3] - 0.005
    # Without the pad the same scene tips the upper box off.
    bare = [dataclasses.replace(o, pads=[]) for o in placed]
    table, _, intrinsics, cam = example_scene()
    spec = build_spec(table, bare, intrinsics, cam, SceneConfig())
    assert not check_stability(write_scene(spec, tmp_path / "bare"), CFG).passed


def test_a_box_well_inside_the_top_below_gets_no_pad(tmp_path):
    upper = object_from_mesh("object_00", trimesh.creation.box((0.04, 0.04, 0.04)),
                             _pose(0.0, 0.0, 0.0605), 500.0, RGBA)
    lower = object_from_mesh("object_01", trimesh.creation.box((0.1, 0.08, 0.04)),
                             _pose(z=0.02), 500.0, RGBA)
    report, placed = _build(tmp_path, [upper, lower])
    assert report.passed and [o.pads for o in placed] == [[], []]


def test_box_leaning_on_a_mug_stays_leaning(tmp_path):
    mug = object_from_mesh("object_01", trimesh.creation.cylinder(0.04, 0.12, sections=32),
                           _pose(0.0, 0.0, 0.06), 500.0, RGBA)
    half_x, half_z, tilt = 0.01, 0.05, np.radians(15.0)
    centre_z = half_z * np.cos(tilt) + half_x * np.sin(tilt)
    centre_x = -0.04 - half_x * np.cos(tilt) - half_z * np.sin(tilt) + 0.0005  # just touching
    box = object_from_mesh("object_00", trimesh.creation.box((2 * half_x, 0.06, 2 * half_z)),
                           _pose(centre_x, 0.0, centre_z, about_y_rad=tilt), 500.0, RGBA)
    report, placed = _build(tmp_path, [box, mug])
    assert report.passed, report
    assert placed[0].touching == ["object_01"] and "table" in placed[0].support
    assert FLAG_FOOTPRINT_EXTENDED not in placed[0].flags  # no base propping it upright


def test_cylinder_lying_on_its_side_does_not_roll(tmp_path):
    # As --collision auto writes a can: a MuJoCo cylinder primitive, here lying along x.
    mesh = trimesh.creation.cylinder(0.03, 0.12, sections=64)
    fit = fit_primitive(mesh, CollisionConfig())
    assert fit.accepted and fit.kind == "cylinder"
    can = object_from_mesh("object_00", mesh, _pose(0.0, 0.0, 0.03, about_y_rad=np.pi / 2),
                           500.0, RGBA, collision_parts=[primitive_mesh(fit)])
    can.geometry = dataclasses.replace(can.geometry, primitive=fit,
                                       mass=primitive_mass_properties(fit, 500.0))
    report, placed = _build(tmp_path, [can])
    assert placed[0].support == ["table"] and placed[0].base_part is not None
    assert report.passed and report.rotation_deg["object_00"] < 0.5, report
    assert report.translation_m["object_00"] < 1e-3


def test_mesh_cylinder_lying_on_a_box_gets_a_flat_base_and_stays(tmp_path):
    # A can completed as hulls (no primitive) lying across a box: a faceted round bottom on a
    # flat top rolls unless the can gets a base at its own lowest point.
    can = object_from_mesh("object_00", trimesh.creation.cylinder(0.03, 0.12, sections=12),
                           _pose(0.0, 0.0, 0.04 + 0.03, about_y_rad=np.pi / 2), 500.0, RGBA)
    box = object_from_mesh("object_01", trimesh.creation.box((0.14, 0.1, 0.04)),
                           _pose(z=0.02), 500.0, RGBA)
    report, placed = _build(tmp_path, [can, box])
    assert placed[0].support == ["object_01"] and placed[0].base_part is not None
    base_bottom = placed[0].collision_vertices_table()[:, 2].min()
    assert base_bottom == pytest.approx(placed[0].collision_vertices_table(with_base=False)[:, 2]
                                        .min(), abs=1e-6)
    assert report.passed, report


def test_drill_like_narrow_completed_base_stands(tmp_path):
    post = trimesh.creation.box((0.02, 0.02, 0.12))
    post.apply_translation([0.0, 0.0, 0.06])
    head = trimesh.creation.box((0.14, 0.04, 0.04))
    head.apply_translation([0.06, 0.0, 0.14])  # heavy head far past the narrow post
    drill = trimesh.boolean.union([post, head], engine="manifold")
    obj = object_from_mesh("object_00", drill, _pose(), 500.0, RGBA,
                           collision_parts=[post.convex_hull, head.convex_hull])
    report, placed = _build(tmp_path, [obj])
    assert FLAG_FOOTPRINT_EXTENDED in placed[0].flags
    assert report.passed, report


def test_box_leaning_on_a_static_wall_leans_on_it(tmp_path):
    wall = trimesh.creation.box((0.02, 0.3, 0.2))
    wall.apply_translation([0.01, 0.0, 0.1])  # its face at x = 0
    # A static part as perception hands it over (types.StaticPart: name, hulls_table).
    statics = [SimpleNamespace(name="static_00", reason="wall", hulls_table=[wall.vertices])]
    half_x, half_z, tilt = 0.01, 0.05, np.radians(15.0)
    centre_x = -half_x * np.cos(tilt) - half_z * np.sin(tilt) + 0.0005
    box = object_from_mesh("object_00", trimesh.creation.box((2 * half_x, 0.06, 2 * half_z)),
                           _pose(centre_x, 0.0, half_z * np.cos(tilt) + half_x * np.sin(tilt),
                                 about_y_rad=tilt), 500.0, RGBA)
    table, _, intrinsics, cam = example_scene()

    def prepare(placed):
        return add_footprint_bases(infer_supports(placed, table, SceneConfig(), statics),
                                   [np.zeros((0, 3))])

    placed = prepare(resolve_overlaps([box], table, SceneConfig(), statics))
    assert placed[0].touching == ["static_00"] and "table" in placed[0].support
    # Settle with the wall in the scene: the box leans on it.
    spec = new_scene_spec(SceneConfig())
    add_table(spec, table, placed, SceneConfig(), np.eye(4))
    add_static_collision(spec, statics)
    add_object_body(spec, placed[0], np.eye(4))
    report = check_stability(write_scene(spec, tmp_path), CFG)
    assert report.passed and report.rotation_deg["object_00"] < 1.0, report


def test_an_outline_narrower_than_a_millimetre_is_none():
    # A sliver footprint makes a sheet-like prism that MuJoCo refuses to hull ("coplanar
    # vertices"), seen in a repair of a benchmark scene.
    from real2sim.sim.support import convex_outline
    sliver = np.array([[0.0, 0.0], [0.0085, 2e-7], [0.004, 1e-7], [0.002, 0.0]])
    assert convex_outline(sliver) is None
    assert convex_outline(np.array([[0.0, 0.0], [0.01, 0.0], [0.01, 0.0009], [0.0, 0.0009]])) \
        is None
    square = np.array([[0.0, 0.0], [0.01, 0.0], [0.01, 0.01], [0.0, 0.01], [0.005, 0.005]])
    assert len(convex_outline(square)) == 4
