"""The golden_scene fixture and --update-golden, driven through pytester."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from real2sim.errors import OutputError
from real2sim.testing.plugin import copy_scene, resolve_golden_path

pytest_plugins = ["pytester"]

INNER_TEST = '''
import os

XML = """<mujoco model="demo">
  <compiler meshdir="meshes"/>
  <option timestep="0.002"/>
  <asset><mesh name="tet" file="tet.obj"/></asset>
  <worldbody>
    <geom name="table" type="box" size="0.3 0.3 0.02" pos="0 0 -0.02"/>
    <body name="object_00" pos="{x} 0 0.02">
      <freejoint/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="1e-5 1e-5 1e-5"/>
      <geom name="object_00_collision_00" type="mesh" mesh="tet"/>
    </body>
  </worldbody>
</mujoco>
"""
TET = "v 0 0 0\\nv 0.05 0 0\\nv 0 0.05 0\\nv 0 0 0.05\\nf 1 3 2\\nf 1 2 4\\nf 1 4 3\\nf 2 3 4\\n"


def test_demo(golden_scene, tmp_path):
    folder = tmp_path / "scene"
    (folder / "meshes").mkdir(parents=True)
    (folder / "meshes" / "tet.obj").write_text(TET)
    shift_m = float(os.environ.get("REAL2SIM_TEST_SHIFT_M", "0"))
    (folder / "scene.xml").write_text(XML.format(x=0.1 + shift_m))
    (folder / "scene.json").write_text('{"objects": []}')
    golden_scene(folder, "demo", pos_tol=0.001)
'''


def run_inner(pytester: pytest.Pytester, *args: str) -> pytest.RunResult:
    # the plugin arrives through its entry point; name it only where autoloading is off
    extra = ("-p", "real2sim.testing.plugin") if os.environ.get(
        "PYTEST_DISABLE_PLUGIN_AUTOLOAD") else ()
    return pytester.runpytest_inprocess(*extra, *args)


def test_missing_golden_fails_with_hint(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_demo=INNER_TEST)
    result = run_inner(pytester)
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*golden scene*demo does not exist*--update-golden*"])
    assert not (pytester.path / "golden" / "demo").exists()


def test_update_writes_golden_then_compares(pytester: pytest.Pytester,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    pytester.makepyfile(test_demo=INNER_TEST)
    result = run_inner(pytester, "--update-golden")
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines(["*real2sim: updated 1 golden scene*"])
    golden = pytester.path / "golden" / "demo"
    assert (golden / "scene.xml").is_file() and (golden / "meshes" / "tet.obj").is_file()
    assert (golden / "scene.json").is_file()

    run_inner(pytester).assert_outcomes(passed=1)

    monkeypatch.setenv("REAL2SIM_TEST_SHIFT_M", "0.003")
    result = run_inner(pytester)
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*changed body 'object_00' world_pos*delta=3 mm > tol 1 mm*",
                                 "*run `pytest --update-golden` and commit*"])

    run_inner(pytester, "--update-golden").assert_outcomes(passed=1)
    run_inner(pytester).assert_outcomes(passed=1)
    assert not list(golden.parent.glob(".*updating"))


def test_option_defined_elsewhere_does_not_clash(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(
        other_plugin="def pytest_addoption(parser):\n"
                     "    parser.addoption('--update-golden', action='store_true')\n",
        test_demo=INNER_TEST)
    pytester.syspathinsert()
    result = run_inner(pytester, "-p", "other_plugin", "--update-golden")
    result.assert_outcomes(passed=1)
    assert (pytester.path / "golden" / "demo" / "scene.xml").is_file()


def test_golden_path_resolution(tmp_path: Path) -> None:
    root = tmp_path / "repo"
    test_file = root / "tests" / "sim" / "test_x.py"
    test_file.parent.mkdir(parents=True)
    assert resolve_golden_path("kitchen", test_file, root) == root / "tests" / "golden" / "kitchen"
    (root / "tests" / "sim" / "golden").mkdir()
    assert resolve_golden_path("kitchen", test_file, root) == (
        root / "tests" / "sim" / "golden" / "kitchen")
    assert resolve_golden_path("kitchen", test_file, root, "data/gold") == (
        root / "data" / "gold" / "kitchen")
    assert resolve_golden_path(tmp_path / "abs", test_file, root) == tmp_path / "abs"
    loose = tmp_path / "loose" / "test_y.py"
    assert resolve_golden_path("k", loose, tmp_path / "elsewhere") == loose.parent / "golden" / "k"


def test_copy_scene_refuses_to_replace_unrelated_folder(tmp_path: Path) -> None:
    scene = tmp_path / "scene"
    scene.mkdir()
    (scene / "scene.xml").write_text("<mujoco/>")
    target = tmp_path / "precious"
    target.mkdir()
    (target / "notes.txt").write_text("keep me")
    with pytest.raises(OutputError, match="refusing to overwrite"):
        copy_scene(scene, target)
    assert (target / "notes.txt").read_text() == "keep me"
    copy_scene(scene, tmp_path / "fresh")
    assert (tmp_path / "fresh" / "scene.xml").read_text() == "<mujoco/>"
