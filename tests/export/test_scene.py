"""read_scene: the scene folder as links, and one clear error for what export cannot write."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from real2sim.errors import InputFileError, SimulationError
from real2sim.export.scene import read_scene


def test_golden_scene_links(golden_scene_dir):
    scene = read_scene(golden_scene_dir)
    assert [link.name for link in scene.links] == [
        "floor", "table", "object_00", "object_01", "object_02", "object_03", "object_04"]
    fixed = {link.name: link.fixed for link in scene.links}
    assert fixed["table"] and fixed["floor"] and not fixed["object_00"]
    table = next(link for link in scene.links if link.name == "table")
    assert [s.name for s in table.colliders] == ["table_collision"]
    assert [s.name for s in table.visuals] == ["table_visual"]
    obj = next(link for link in scene.links if link.name == "object_01")
    # every hull and the footprint base collide; the visual mesh does not
    meshes = Path(golden_scene_dir) / "meshes"
    hulls = sorted(p.stem for p in meshes.glob("object_01_collision_*"))
    assert len(hulls) >= 2
    assert sorted(s.name for s in obj.colliders) == sorted(hulls + ["object_01_base"])
    assert [s.name for s in obj.visuals] == ["object_01_visual"]
    # the mass MuJoCo compiled is the one scene.json records (6 significant digits there)
    recorded = {o["name"]: o["mass_kg"] for o in
                json.loads((Path(golden_scene_dir) / "scene.json").read_text())["objects"]}
    assert obj.mass == pytest.approx(recorded["object_01"], rel=1e-5)


def test_static_parts_become_fixed_links(mixed_scene_dir):
    scene = read_scene(mixed_scene_dir)
    static = next(link for link in scene.links if link.name == "static_00")
    assert static.fixed and static.mass == 0.0
    assert [s.name for s in static.colliders] == ["static_00_collision_00"]
    assert [s.name for s in static.visuals] == ["static_00_visual_00"]


def test_collision_meshes_are_outward_convex_hulls(golden_scene_dir):
    for link in read_scene(golden_scene_dir).links:
        for shape in link.colliders:
            if shape.kind != "mesh":
                continue
            mesh = trimesh.Trimesh(shape.vertices, shape.faces, process=False)
            assert mesh.is_convex and mesh.is_watertight and mesh.volume > 0, shape.name


def _write(tmp_path: Path, body: str) -> Path:
    folder = tmp_path / "scene"
    folder.mkdir()
    (folder / "scene.xml").write_text(
        f'<mujoco><compiler angle="radian"/><worldbody>{body}</worldbody></mujoco>')
    return folder


def test_fixed_body_is_a_fixed_link_at_its_pose(tmp_path):
    scene = read_scene(_write(tmp_path, '<body name="shelf" pos="0 0 1" euler="0 0 0.5">'
                                        '<geom type="box" size="0.1 0.1 0.1"/></body>'))
    (shelf,) = [link for link in scene.links if link.name == "shelf"]
    assert shelf.fixed and shelf.mass == 0.0
    np.testing.assert_allclose(shelf.pos, [0, 0, 1])
    np.testing.assert_allclose(shelf.quat, [np.cos(0.25), 0, 0, np.sin(0.25)], atol=1e-12)


@pytest.mark.parametrize("body, fragment", [
    ('<body name="arm"><joint type="hinge"/><geom size="0.1"/></body>', "'arm' has joints"),
    ('<body name="a"><freejoint/><geom size="0.1"/><body name="b"><geom size="0.1"/></body></body>',
     "'b' is nested"),
    ('<geom name="egg" type="ellipsoid" size="0.1 0.2 0.3"/>', "'egg'"),
])
def test_unsupported_scene_names_the_element(tmp_path, body, fragment):
    with pytest.raises(InputFileError, match=fragment):
        read_scene(_write(tmp_path, body))


def test_missing_or_broken_scene(tmp_path):
    with pytest.raises(InputFileError, match="no such scene folder"):
        read_scene(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputFileError, match="has no scene.xml"):
        read_scene(tmp_path / "empty")
    broken = _write(tmp_path, '<geom type="mesh" mesh="missing"/>')
    with pytest.raises(SimulationError, match="MuJoCo cannot compile"):
        read_scene(broken)
