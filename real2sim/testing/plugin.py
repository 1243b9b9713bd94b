"""pytest plugin: golden scene files and `pytest --update-golden`.

Registered as a pytest11 entry point, so it loads in every pytest run of the environment: it
only adds an option, an ini key and a fixture, imports nothing heavy at import time and does
nothing unless a test uses `golden_scene`.

    def test_kitchen(golden_scene, tmp_path):
        build_my_scene(tmp_path / "scene")
        golden_scene(tmp_path / "scene", "kitchen", pos_tol=0.002)

A relative golden name resolves inside the golden folder: the `golden_dir` ini value (relative
to the rootdir) if set, else the nearest existing `golden/` folder from the test file's folder
up to the rootdir, else <rootdir>/tests/golden when <rootdir>/tests exists, else golden/ next to
the test file. An absolute path is used as is. A golden is a folder holding scene.xml, and
meshes/ and scene.json when the actual scene has them. Both are compared: the MJCF with
`real2sim diff` tolerances, scene.json field by field (real2sim.testing.scene_json: names,
flags and the validation verdict exactly, numbers within the same tolerances).
"""
from __future__ import annotations

import argparse
import shutil
from pathlib import Path
from typing import Callable

import pytest

_UPDATED = pytest.StashKey[list]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("real2sim", "real2sim golden scenes")
    try:
        group.addoption("--update-golden", action="store_true", default=False,
                        dest="update_golden",
                        help="overwrite golden scenes with the actual ones instead of "
                             "comparing (never in CI; review and commit the result)")
    except (ValueError, argparse.ArgumentError):  # another plugin defined it first: use theirs
        pass
    try:
        parser.addini("golden_dir", "folder of golden scenes, relative to the rootdir "
                                    "(default: nearest golden/ folder, else tests/golden)")
    except (ValueError, argparse.ArgumentError):
        pass


def resolve_golden_path(golden: str | Path, test_path: Path, rootpath: Path,
                        golden_dir: str = "") -> Path:
    """Where golden `golden` of the test file `test_path` lives (rules in the module docs)."""
    golden = Path(golden)
    if golden.is_absolute():
        return golden
    if golden_dir:
        return rootpath / golden_dir / golden
    folder = test_path.parent
    while True:
        if (folder / "golden").is_dir():
            return folder / "golden" / golden
        if folder == rootpath or folder.parent == folder or rootpath not in folder.parents:
            break
        folder = folder.parent
    if (rootpath / "tests").is_dir():
        return rootpath / "tests" / "golden" / golden
    return test_path.parent / "golden" / golden


def copy_scene(actual: str | Path, target: Path) -> Path:
    """Copy scene `actual` (a folder or MJCF file) to folder `target` as target/scene.xml plus
    meshes/, scene.json, the compiler's meshdir/texturedir and sibling .xml files (includes).

    target is replaced as a whole; an existing target must look like a golden (hold
    scene.xml) or be empty, so a mistyped path never deletes unrelated files.
    """
    import mujoco

    from real2sim.errors import OutputError
    from real2sim.sim.diff import resolve_scene_xml

    xml = resolve_scene_xml(actual)
    source = xml.parent
    if target.exists() and not (target / "scene.xml").is_file() and any(target.iterdir()):
        raise OutputError(f"{target}: exists but holds no scene.xml, refusing to overwrite it "
                          "with a golden scene; remove it or choose another golden name")
    folders = {"meshes"}
    try:
        spec = mujoco.MjSpec.from_file(str(xml))
        folders |= {d for d in (spec.meshdir, spec.texturedir) if d}
    except ValueError:
        pass  # a broken file still gets copied; the comparison after the copy reports it
    staging = target.parent / f".{target.name}.updating"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    shutil.copy2(xml, staging / "scene.xml")
    for other in sorted(source.glob("*.xml")):
        if other != xml and other.name != "scene.xml":
            shutil.copy2(other, staging / other.name)
    if (source / "scene.json").is_file():
        shutil.copy2(source / "scene.json", staging / "scene.json")
    for name in sorted(folders):
        folder = (source / name).resolve()
        if folder.is_dir() and source.resolve() in folder.parents:
            shutil.copytree(folder, staging / name)
    if target.exists():
        shutil.rmtree(target)
    staging.rename(target)
    return target


@pytest.fixture
def golden_scene(request: pytest.FixtureRequest) -> Callable:
    """check(actual, golden, **tolerances) -> SceneDiff: compare scene `actual` with golden
    `golden` via assert_scenes_close (tolerances as there); with --update-golden, first
    overwrite the golden with the actual scene. A missing golden fails with a hint."""
    config = request.config

    def check(actual: str | Path, golden: str | Path, **tolerances):
        from real2sim.testing import assert_scenes_close

        target = resolve_golden_path(golden, Path(request.path), config.rootpath,
                                     config.getini("golden_dir") or "")
        if config.getoption("--update-golden", default=False):
            copy_scene(actual, target)
            config.stash.setdefault(_UPDATED, []).append(str(target))
        elif not (target / "scene.xml").is_file():
            pytest.fail(f"golden scene {target} does not exist (no scene.xml); run "
                        "`pytest --update-golden` once to create it from the actual scene "
                        f"{actual}, then review and commit it", pytrace=False)
        try:
            return assert_scenes_close(actual, target, **tolerances)
        except AssertionError as exc:
            pytest.fail(f"{exc}\n\nA is the actual scene, B the golden. If the change is "
                        f"intended, run `pytest --update-golden` and commit {target}",
                        pytrace=False)

    return check


def pytest_terminal_summary(terminalreporter, exitstatus, config: pytest.Config) -> None:
    updated = config.stash.get(_UPDATED, [])
    if updated:
        terminalreporter.write_sep("-", f"real2sim: updated {len(updated)} golden scene(s)")
        for path in updated:
            terminalreporter.write_line(f"  {path}")
