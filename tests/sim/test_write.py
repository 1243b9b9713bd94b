"""write_scene / place_and_write_scene: deterministic bytes, relative paths, MuJoCo errors surfaced."""
from __future__ import annotations

import dataclasses
import os

import mujoco
import numpy as np
import pytest

from real2sim.config import SceneConfig
from real2sim.errors import SimulationError
from real2sim.sim.spec import build_spec
from real2sim.sim.write import (load_model, place_and_write_scene, read_scene_files,
                                restore_scene_files, write_scene)

from sim_scenes import assemble_scene, example_scene


def _files(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_write_twice_is_byte_identical(tmp_path):
    table, objects, intrinsics, cam = example_scene()
    first = assemble_scene(table, objects, intrinsics, cam, SceneConfig(), tmp_path / "a")
    second = assemble_scene(table, objects, intrinsics, cam, SceneConfig(), tmp_path / "b")
    files_a, files_b = _files(first.parent), _files(second.parent)
    assert files_a == files_b
    assert "scene.xml" in files_a and "meshes/object_02_collision_00.obj" in files_a
    assert len([f for f in files_a if f.startswith("meshes/")]) == 6


def test_written_scene_loads_from_disk_with_relative_paths(tmp_path):
    table, objects, intrinsics, cam = example_scene()
    xml_path = write_scene(build_spec(table, objects, intrinsics, cam, SceneConfig()), tmp_path)
    text = xml_path.read_text()
    assert str(tmp_path) not in text
    assert 'meshdir="meshes"' in text and 'file="object_00_visual.obj"' in text
    model = mujoco.MjModel.from_xml_path(str(xml_path))
    assert model.nmesh == 6 and model.nbody == 4
    obj_text = (tmp_path / "meshes" / "object_00_visual.obj").read_text()
    first_face = next(line for line in obj_text.splitlines() if line.startswith("f "))
    assert min(int(i) for i in first_face.split()[1:]) >= 1
    assert "#" not in obj_text


def test_place_and_write_reports_shifts(tmp_path):
    table, objects, intrinsics, cam = example_scene()
    sunk = objects[0].table_from_body.copy()
    sunk[2, 3] -= 0.01
    objects[0] = dataclasses.replace(objects[0], table_from_body=sunk)
    xml_path, placed = place_and_write_scene(table, objects, intrinsics, cam, SceneConfig(),
                                             tmp_path)
    assert placed[0].overlap_shift_table[2] == pytest.approx(0.01, abs=5e-4)
    assert "lifted_out_of_table" in placed[0].flags
    model = load_model(xml_path)
    assert model.body_pos[model.body("object_00").id][2] == pytest.approx(0.03, abs=5e-4)


def test_broken_xml_raises_with_mujoco_message(tmp_path):
    bad = tmp_path / "scene.xml"
    bad.write_text('<mujoco><worldbody><geom type="box" size="0.1"/><body name="a">'
                   '<geom type="nonsense"/></body></worldbody></mujoco>')
    with pytest.raises(SimulationError) as info:
        load_model(bad)
    message = str(info.value)
    assert str(bad) in message and "nonsense" in message


def test_missing_file_raises(tmp_path):
    with pytest.raises(SimulationError, match="does not exist"):
        load_model(tmp_path / "nope.xml")


def test_spec_without_mesh_bytes_raises(tmp_path):
    table, objects, intrinsics, cam = example_scene()
    spec = build_spec(table, objects, intrinsics, cam, SceneConfig())
    del spec.assets["object_01_visual.obj"]
    with pytest.raises(SimulationError, match="object_01_visual.obj"):
        write_scene(spec, tmp_path)


def test_mesh_geoms_match_input_geometry(tmp_path):
    table, objects, intrinsics, cam = example_scene()
    xml_path = assemble_scene(table, objects, intrinsics, cam, SceneConfig(), tmp_path)
    model = load_model(xml_path)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    # The compiled AABB of the first box's collision geom matches its 6 cm edge.
    geom = model.geom("object_00_collision_00").id
    verts = model.mesh_vert[model.mesh_vertadr[model.geom_dataid[geom]]:][:8]
    verts_scene = verts @ data.geom_xmat[geom].reshape(3, 3).T + data.geom_xpos[geom]
    np.testing.assert_allclose(verts_scene.max(0) - verts_scene.min(0), [0.06, 0.06, 0.06],
                               atol=1e-6)


def test_a_rewritten_scene_reloads_its_new_meshes(tmp_path):
    # A repair rewrites the scene folder under the same file names within the same second;
    # MuJoCo's asset cache (keyed by name and modification time) must not hand back the old
    # meshes (real2sim.sim disables it).
    table, objects, intrinsics, cam = example_scene()
    xml = write_scene(build_spec(table, objects, intrinsics, cam, SceneConfig()), tmp_path)
    before = load_model(xml)
    grown = [dataclasses.replace(
        objects[0], geometry=dataclasses.replace(
            objects[0].geometry,
            collision_parts=[p.copy().apply_scale(1.5) for p in objects[0].geometry.collision_parts]))
        ] + list(objects[1:])
    stat = xml.stat()
    xml = write_scene(build_spec(table, grown, intrinsics, cam, SceneConfig()), tmp_path)
    mesh = f"{objects[0].name}_collision_00"
    for path in (tmp_path / "meshes").glob("*.obj"):  # the same mtime, as within one second
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    after = load_model(xml)
    assert _mesh_size(after, mesh) == pytest.approx(1.5 * _mesh_size(before, mesh), rel=1e-3)


def test_a_scene_loaded_again_is_an_independent_copy_of_the_same_model(tmp_path):
    # load_model memoises compiled models by the bytes MuJoCo reads: a second load of the
    # unchanged folder is the same model, and a caller changing its options (the default-
    # options check does) changes nobody else's.
    table, objects, intrinsics, cam = example_scene()
    xml = write_scene(build_spec(table, objects, intrinsics, cam, SceneConfig()), tmp_path)
    first = load_model(xml)
    first.opt.timestep = 0.5
    first.geom_friction[:] = 0.0
    second = load_model(xml)
    fresh = mujoco.MjModel.from_xml_path(str(xml))
    assert second.opt.timestep == fresh.opt.timestep != 0.5
    np.testing.assert_array_equal(second.geom_friction, fresh.geom_friction)
    np.testing.assert_array_equal(second.mesh_vert, fresh.mesh_vert)
    (tmp_path / "meshes" / "object_00_visual.obj").unlink()  # a named file gone: loads fail
    with pytest.raises(SimulationError, match="object_00_visual.obj"):
        load_model(xml)


def _mesh_size(model: mujoco.MjModel, name: str) -> float:
    """Largest extent (m) of a compiled mesh's vertices."""
    start, count = model.mesh_vertadr[model.mesh(name).id], model.mesh_vertnum[model.mesh(name).id]
    return float(np.ptp(model.mesh_vert[start:start + count], axis=0).max())


def test_scene_files_put_back_give_the_folder_that_was_kept(tmp_path):
    # The carving fallback keeps an earlier attempt's files and puts them back over a later
    # write that has other meshes (more parts, other names): the folder must be the kept one.
    table, objects, intrinsics, cam = example_scene()
    write_scene(build_spec(table, objects, intrinsics, cam, SceneConfig()), tmp_path)
    kept = read_scene_files(tmp_path)
    assert kept == _files(tmp_path)
    obj = objects[0]
    more_parts = dataclasses.replace(obj, geometry=dataclasses.replace(
        obj.geometry, collision_parts=[*obj.geometry.collision_parts,
                                       obj.geometry.collision_parts[0].copy().apply_scale(0.5)]))
    write_scene(build_spec(table, [more_parts, *objects[1:]], intrinsics, cam, SceneConfig()),
                tmp_path)
    assert _files(tmp_path) != kept
    xml = restore_scene_files(tmp_path, kept)
    assert _files(tmp_path) == kept
    assert load_model(xml).nmesh == 6
