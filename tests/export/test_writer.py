"""export_scene and `real2sim export`: deterministic, atomic, one clear line for each error,
and nothing heavy imported by a plain build."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest
from typer.testing import CliRunner

from real2sim.errors import ConfigError, OutputError
from real2sim.export import writer
from real2sim.export.writer import FORMATS, default_out_dir, export_scene
from real2sim_cli import export_commands  # noqa: F401  registers export
from real2sim_cli.main import app

runner = CliRunner()


def _contents(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("format_name", sorted(FORMATS))
def test_same_scene_same_bytes_and_no_absolute_path(mixed_scene_dir, tmp_path, format_name):
    first = export_scene(mixed_scene_dir, format_name, tmp_path / "a")
    export_scene(mixed_scene_dir, format_name, tmp_path / "b")
    a, b = _contents(tmp_path / "a"), _contents(tmp_path / "b")
    assert a == b
    assert sorted(a) == first.files
    for data in a.values():
        assert str(tmp_path).encode() not in data and str(mixed_scene_dir).encode() not in data


def test_manifest_lists_links_and_what_the_format_drops(golden_scene_dir, tmp_path):
    result = export_scene(golden_scene_dir, "sdf", tmp_path / "out")
    manifest = json.loads((tmp_path / "out" / "export.json").read_text())
    assert manifest["format"] == "sdf" and manifest["entry"] == "scene.sdf"
    assert [link["name"] for link in manifest["links"]][:2] == ["floor", "table"]
    # every collision geom MuJoCo compiles from the scene is one collider of the export
    model = mujoco.MjModel.from_xml_path(str(Path(golden_scene_dir) / "scene.xml"))
    colliding = sum(bool(model.geom_contype[g] or model.geom_conaffinity[g])
                    for g in range(model.ngeom))
    assert sum(link["colliders"] for link in manifest["links"]) == result.colliders == colliding
    assert manifest["kept"] and any("camera" in item for item in manifest["dropped"])


def test_default_out_dir_is_beside_the_scene(golden_scene_dir):
    assert default_out_dir(golden_scene_dir, "usd") == golden_scene_dir.parent / "example_usd"


def test_existing_output_is_refused_then_replaced(mixed_scene_dir, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(OutputError, match="--overwrite"):
        export_scene(mixed_scene_dir, "urdf", out)
    assert (out / "keep.txt").read_text() == "mine"
    export_scene(mixed_scene_dir, "urdf", out, overwrite=True)
    assert not (out / "keep.txt").exists() and (out / "scene.urdf").is_file()


def test_output_over_the_scene_itself_is_refused(mixed_scene_dir):
    for out in (mixed_scene_dir, mixed_scene_dir.parent):
        with pytest.raises(OutputError, match="is the scene folder or holds it"):
            export_scene(mixed_scene_dir, "sdf", out, overwrite=True)
    assert (mixed_scene_dir / "scene.xml").is_file()


def test_a_failing_writer_leaves_nothing_behind(mixed_scene_dir, tmp_path, monkeypatch):
    def half_then_fail(scene, folder):
        (folder / "scene.urdf").write_text("partial")
        raise OutputError("disk full")

    broken = writer.Format("scene.urdf", half_then_fail, (), ())
    monkeypatch.setitem(writer.FORMATS, "urdf", broken)
    with pytest.raises(OutputError, match="disk full"):
        export_scene(mixed_scene_dir, "urdf", tmp_path / "out")
    assert list(tmp_path.iterdir()) == []


def test_unknown_format_lists_the_valid_ones(mixed_scene_dir, tmp_path):
    with pytest.raises(ConfigError, match="valid: sdf, urdf, usd"):
        export_scene(mixed_scene_dir, "fbx", tmp_path / "out")


def _one_line_error(result, code: int, fragment: str) -> None:
    assert result.exit_code == code, result.output
    text = result.output.strip()
    assert text.startswith("error:") and "Traceback" not in text and fragment in text, text


def test_cli_export_and_its_errors(mixed_scene_dir, tmp_path):
    out = tmp_path / "out"
    result = runner.invoke(app, ["export", str(mixed_scene_dir), "--format", "USD", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "scene.usda" in result.output and (out / "scene.usda").is_file()
    _one_line_error(runner.invoke(app, ["export", str(mixed_scene_dir), "--format", "usd",
                                        "--out", str(out)]), OutputError.exit_code, "--overwrite")
    _one_line_error(runner.invoke(app, ["export", str(mixed_scene_dir), "--format", "obj"]),
                    ConfigError.exit_code, "valid: sdf, urdf, usd")
    _one_line_error(runner.invoke(app, ["export", str(tmp_path / "none"), "--format", "sdf"]),
                    3, "no such scene folder")


def test_build_and_export_modules_import_no_heavy_dependency():
    code = ("import sys, real2sim.pipeline, real2sim_cli.main, real2sim_cli.data_commands, "
            "real2sim_cli.export_commands, real2sim.export.writer; "
            "print(sorted(m for m in ('pxr', 'yourdfpy', 'ray') if m in sys.modules))")
    found = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert found.stdout.strip() == "[]"
