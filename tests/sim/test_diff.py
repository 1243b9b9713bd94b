"""Semantic scene diff: equal copies compare equal, each kind of edit is found."""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import mujoco
import pytest
from real2sim.errors import ConfigError, InputFileError, SimulationError
from real2sim.sim.diff import diff_scenes
from real2sim.sim.diff_records import mesh_volume
from real2sim.sim.diff_report import format_diff_text

CUBE_V = [(x, y, z) for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)]
CUBE_F = [(0, 2, 1), (1, 2, 3), (4, 5, 6), (5, 7, 6), (0, 1, 4), (1, 5, 4),
          (2, 6, 3), (3, 6, 7), (0, 4, 2), (2, 4, 6), (1, 3, 5), (3, 7, 5)]
WEDGE_V = [(-1, -1, -1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1), (1, -1, 1), (-1, 1, 1)]
WEDGE_F = [(0, 2, 1), (3, 4, 5), (0, 1, 4), (0, 4, 3), (0, 3, 5), (0, 5, 2), (1, 2, 5),
           (1, 5, 4)]


def write_obj(path: Path, verts, faces, half_m: float) -> None:
    lines = [f"v {x * half_m:.6f} {y * half_m:.6f} {z * half_m:.6f}" for x, y, z in verts]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def write_scene(folder: Path, shift_m: float = 0.0, yaw_deg: float = 0.0, mass_scale: float = 1.0,
                drop_object_02: bool = False, cube_half_m: float = 0.02,
                timestep: float = 0.002, cone: str = "elliptic") -> Path:
    """A table box and three free bodies with mesh geoms and explicit inertials.

    The edits act on object_01 (shift along x, yaw about z, mass), on the cube mesh (size) and
    on the options; object_02 can be left out.
    """
    (folder / "meshes").mkdir(parents=True, exist_ok=True)
    write_obj(folder / "meshes" / "cube.obj", CUBE_V, CUBE_F, cube_half_m)
    write_obj(folder / "meshes" / "wedge.obj", WEDGE_V, WEDGE_F, 0.03)
    half = math.radians(yaw_deg) / 2
    object_02 = "" if drop_object_02 else """
    <body name="object_02" pos="-0.1 0.05 0.03">
      <freejoint name="object_02_joint"/>
      <inertial pos="0 0 0" mass="0.2" diaginertia="2e-5 3e-5 4e-5"/>
      <geom name="object_02_visual" class="visual" type="mesh" mesh="wedge"/>
      <geom class="collision" type="box" size="0.03 0.03 0.03"/>
      <geom class="collision" type="sphere" size="0.01" pos="0 0 0.03"/>
    </body>"""
    xml = f"""<mujoco model="test_scene">
  <compiler meshdir="meshes" angle="radian"/>
  <option timestep="{timestep}" cone="{cone}" impratio="10" integrator="implicitfast"/>
  <default>
    <default class="visual"><geom group="2" contype="0" conaffinity="0"/></default>
    <default class="collision"><geom group="3" friction="0.8 0.005 0.0001"/></default>
  </default>
  <asset>
    <mesh name="cube" file="cube.obj"/>
    <mesh name="wedge" file="wedge.obj"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <camera name="input_camera" pos="0.6 0 0.5" xyaxes="0 1 0 -0.6 0 0.8" fovy="50"/>
    <geom name="table" class="collision" type="box" size="0.4 0.3 0.02" pos="0 0 -0.02"/>
    <body name="object_00" pos="0.1 0 0.02">
      <freejoint name="object_00_joint"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="1e-5 1e-5 1e-5"/>
      <geom name="object_00_visual" class="visual" type="mesh" mesh="cube"/>
      <geom name="object_00_collision_00" class="collision" type="mesh" mesh="cube"/>
    </body>
    <body name="object_01" pos="{0.0 + shift_m} 0.1 0.03" quat="{math.cos(half)} 0 0 {math.sin(half)}">
      <freejoint name="object_01_joint"/>
      <inertial pos="0 0 0.001" mass="{0.15 * mass_scale}" diaginertia="3e-5 2e-5 1e-5"/>
      <geom name="object_01_visual" class="visual" type="mesh" mesh="wedge"/>
      <geom name="object_01_collision_00" class="collision" type="mesh" mesh="wedge"/>
    </body>{object_02}
  </worldbody>
</mujoco>
"""
    (folder / "scene.xml").write_text(xml)
    return folder


@pytest.fixture
def scene(tmp_path: Path) -> Path:
    return write_scene(tmp_path / "a")


def changed(diff, element: str, name: str, field: str):
    hits = [c for c in diff.changes if (c.element, c.name, c.field) == (element, name, field)]
    assert hits, f"no change {element} {name} {field} in:\n{format_diff_text(diff)}"
    return hits[0]


def test_scene_equals_itself_as_file_and_folder(scene: Path) -> None:
    diff = diff_scenes(scene / "scene.xml", scene, exact_mesh=True)
    assert diff.equal, format_diff_text(diff)
    assert diff.matched["body"] == 3 and diff.matched["geom"] == 8 and diff.matched["mesh"] == 2
    assert diff.matched["camera"] == 1 and diff.matched["light"] == 1


def test_reserialised_copy_is_equal(scene: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(scene / "meshes", copy / "meshes")
    (copy / "scene.xml").write_text(mujoco.MjSpec.from_file(str(scene / "scene.xml")).to_xml())
    assert (copy / "scene.xml").read_text() != (scene / "scene.xml").read_text()
    diff = diff_scenes(scene, copy, exact_mesh=True)
    assert diff.equal, format_diff_text(diff)


def test_defaults_written_out_compare_equal(scene: Path, tmp_path: Path) -> None:
    text = (scene / "scene.xml").read_text()
    expanded = text.replace('<geom name="table" class="collision" type="box"',
                            '<geom group="3" type="box" friction="0.8 0.005 0.0001" name="table"')
    assert expanded != text
    other = tmp_path / "expanded"
    shutil.copytree(scene, other)
    (other / "scene.xml").write_text(expanded)
    assert diff_scenes(scene, other).equal


def test_finds_2mm_shift_but_not_half_mm(scene: Path, tmp_path: Path) -> None:
    diff = diff_scenes(scene, write_scene(tmp_path / "b", shift_m=0.002), pos_tol=0.001)
    change = changed(diff, "body", "object_01", "world_pos")
    assert change.delta == pytest.approx(0.002, abs=1e-9) and change.tol == 0.001
    assert change.unit == "m" and change.kind == "changed"
    changed(diff, "geom", "object_01_collision_00", "world_pos")
    assert {c.name for c in diff.changes} <= {"object_01", "object_01_visual",
                                              "object_01_collision_00", "object_01_joint"}
    assert diff_scenes(scene, write_scene(tmp_path / "c", shift_m=0.0005), pos_tol=0.001).equal


def test_finds_3_degree_turn(scene: Path, tmp_path: Path) -> None:
    diff = diff_scenes(scene, write_scene(tmp_path / "b", yaw_deg=3.0), rot_tol_deg=1.0)
    assert changed(diff, "body", "object_01", "quat").delta == pytest.approx(3.0, abs=1e-4)
    assert changed(diff, "body", "object_01", "world_quat").unit == "deg"
    assert diff_scenes(scene, write_scene(tmp_path / "c", yaw_deg=0.5), rot_tol_deg=1.0).equal


def test_finds_5_percent_mass_change(scene: Path, tmp_path: Path) -> None:
    diff = diff_scenes(scene, write_scene(tmp_path / "b", mass_scale=1.05), mass_rtol=0.01)
    change = changed(diff, "body", "object_01", "mass")
    assert change.a == pytest.approx(0.15) and change.b == pytest.approx(0.1575)
    assert change.delta == pytest.approx(0.05 / 1.05, rel=1e-6)
    assert diff_scenes(scene, write_scene(tmp_path / "c", mass_scale=1.005),
                       mass_rtol=0.01).equal


def test_finds_removed_object_and_its_unnamed_geoms(scene: Path, tmp_path: Path) -> None:
    diff = diff_scenes(scene, write_scene(tmp_path / "b", drop_object_02=True))
    removed = {(c.element, c.name) for c in diff.changes if c.kind == "removed"}
    assert ("body", "object_02") in removed and ("joint", "object_02_joint") in removed
    assert {("geom", "object_02/geom[0]"), ("geom", "object_02/geom[1]"),
            ("geom", "object_02_visual")} <= removed
    assert diff.counts()["added"] == 0
    back = diff_scenes(tmp_path / "b", scene)
    assert ("body", "object_02") in {(c.element, c.name) for c in back.changes
                                     if c.kind == "added"}


def test_finds_scaled_mesh(scene: Path, tmp_path: Path) -> None:
    diff = diff_scenes(scene, write_scene(tmp_path / "b", cube_half_m=0.022))
    volume = changed(diff, "mesh", "cube", "volume")
    assert volume.a == pytest.approx(0.04 ** 3, rel=1e-5)
    assert volume.b == pytest.approx(0.044 ** 3, rel=1e-5)
    changed(diff, "mesh", "cube", "extents")
    changed(diff, "geom", "object_00_collision_00", "size")
    # a 0.1 % edit hides inside geom_rtol but not from the content hash
    tiny = write_scene(tmp_path / "c", cube_half_m=0.02002)
    assert diff_scenes(scene, tiny).equal
    assert changed(diff_scenes(scene, tiny, exact_mesh=True), "mesh", "cube", "hash").delta is None


def test_finds_changed_options(scene: Path, tmp_path: Path) -> None:
    diff = diff_scenes(scene, write_scene(tmp_path / "b", timestep=0.001, cone="pyramidal"))
    assert changed(diff, "option", "option", "timestep").b == pytest.approx(0.001)
    cone = changed(diff, "option", "option", "cone")
    assert (cone.a, cone.b) == ("elliptic", "pyramidal")
    assert len(diff.changes) == 2


def test_broken_file_raises_with_mujoco_message(tmp_path: Path) -> None:
    bad = tmp_path / "broken.xml"
    bad.write_text('<mujoco><worldbody><geom type="box" sise="1 1 1"/></worldbody></mujoco>')
    with pytest.raises(SimulationError) as info:
        diff_scenes(bad, bad)
    message = str(info.value)
    assert "broken.xml" in message and "sise" in message


def test_missing_paths_and_bad_tolerance(scene: Path, tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="no such file"):
        diff_scenes(scene, tmp_path / "nothing.xml")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputFileError, match="no scene.xml"):
        diff_scenes(scene, tmp_path / "empty")
    with pytest.raises(ConfigError, match="pos_tol"):
        diff_scenes(scene, scene, pos_tol=-1.0)


def test_json_and_reports_are_readable(scene: Path, tmp_path: Path) -> None:
    diff = diff_scenes(scene, write_scene(tmp_path / "b", shift_m=0.002, drop_object_02=True))
    data = json.loads(diff.to_json())
    assert data["equal"] is False and len(data["changes"]) == len(diff.changes)
    assert {"kind", "element", "name", "field", "a", "b", "delta", "tol"} <= set(
        data["changes"][0])
    assert diff.to_json() == diff_scenes(scene, tmp_path / "b").to_json()  # deterministic
    plain = format_diff_text(diff)
    assert "changed body 'object_01' world_pos" in plain and "> tol 1 mm" in plain
    assert "removed body 'object_02'" in plain
    assert "equal within tolerance" in format_diff_text(diff_scenes(scene, scene))


def test_mesh_volume_of_unit_cube_ignores_winding() -> None:
    import numpy as np

    verts = np.array(CUBE_V, float) * 0.5
    faces = np.array(CUBE_F)
    assert mesh_volume(verts, faces) == pytest.approx(1.0)
    assert mesh_volume(verts, faces[:, ::-1]) == pytest.approx(1.0)


def test_colour_change_is_unitless(scene: Path, tmp_path: Path) -> None:
    other = tmp_path / "red"
    shutil.copytree(scene, other)
    text = (scene / "scene.xml").read_text()
    (other / "scene.xml").write_text(text.replace(
        '<geom name="table" class="collision"', '<geom name="table" rgba="1 0 0 1" class="collision"'))
    change = changed(diff_scenes(scene, other), "geom", "table", "rgba")
    assert change.unit == "" and change.delta == pytest.approx(0.5)
    assert "mm" not in format_diff_text(diff_scenes(scene, other))


def _primitive_scene(folder: Path, kind: str, size: str, quat: str) -> Path:
    """One free body with one collision geom of `kind` at orientation `quat` (wxyz)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.xml").write_text(f"""<mujoco model="primitive">
  <worldbody>
    <body name="object_00" pos="0 0 0.1">
      <freejoint/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="1e-5 1e-5 1e-5"/>
      <geom name="object_00_collision" type="{kind}" size="{size}" quat="{quat}"/>
    </body>
  </worldbody>
</mujoco>
""")
    return folder


@pytest.mark.parametrize("kind, size, same, turned", [
    # a turn about a cylinder's or capsule's own axis, or end over end, is the same shape
    ("cylinder", "0.03 0.05", "0.9063 0 0 0.4226", "0.9962 0.0872 0 0"),
    ("capsule", "0.02 0.04", "0 1 0 0", "0.9962 0 0.0872 0"),
    ("sphere", "0.03", "0.7071 0.7071 0 0", None),  # any turn: the same sphere
    ("box", "0.03 0.02 0.01", "0 0 0 1", "0.9962 0 0 0.0872"),  # a half turn about z
])
def test_turns_within_a_primitives_symmetry_are_equal_and_others_found(
        tmp_path: Path, kind: str, size: str, same: str, turned: str | None) -> None:
    a = _primitive_scene(tmp_path / "a", kind, size, "1 0 0 0")
    equal = diff_scenes(a, _primitive_scene(tmp_path / "same", kind, size, same),
                        rot_tol_deg=1.0)
    assert equal.equal, format_diff_text(equal)
    if turned is not None:  # a 10 degree tilt of the shape itself is still found
        diff = diff_scenes(a, _primitive_scene(tmp_path / "turned", kind, size, turned),
                           rot_tol_deg=1.0)
        assert changed(diff, "geom", "object_00_collision", "quat").delta == pytest.approx(
            10.0, abs=0.05)
