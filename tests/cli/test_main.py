"""CLI behaviour: exit codes and one-line messages, driven through typer's test runner."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from real2sim_cli.main import app
from real2sim_cli import data_commands  # noqa: F401  registers synth/eval/train

EXAMPLE = Path(__file__).resolve().parents[2] / "assets" / "examples" / "tabletop"
runner = CliRunner()


def invoke(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def assert_one_line_error(result, code: int, *fragments: str) -> None:
    assert result.exit_code == code, result.output
    text = result.output.strip()
    assert "Traceback" not in text
    assert text.startswith("error:"), text
    for fragment in fragments:
        assert fragment in text, text


def test_help_lists_every_command():
    result = invoke("--help")
    assert result.exit_code == 0
    for command in ("build", "validate", "view", "diff", "synth", "eval", "train"):
        assert command in result.output


def test_missing_colour_file_exits_3(tmp_path):
    result = invoke("build", tmp_path / "nope.png", tmp_path / "depth.png", "--out", tmp_path / "o")
    assert_one_line_error(result, 3, "nope.png")
    assert not (tmp_path / "o").exists()


def test_unknown_backend_lists_choices(tmp_path):
    result = invoke("build", EXAMPLE / "color.png", EXAMPLE / "depth.png", "--backend", "nerf",
                    "--out", tmp_path / "o")
    assert_one_line_error(result, 6, "nerf", "geometric")
    assert not (tmp_path / "o").exists()


def test_unknown_camera_preset_lists_known_ones(tmp_path):
    result = invoke("build", EXAMPLE / "color.png", EXAMPLE / "depth.png", "--camera", "gopro",
                    "--out", tmp_path / "o")
    assert_one_line_error(result, 5, "gopro", "realsense_d435")


def test_eight_bit_depth_is_refused(tmp_path):
    Image.fromarray(np.full((48, 64, 3), 120, np.uint8)).save(tmp_path / "depth.png")
    Image.fromarray(np.zeros((48, 64, 3), np.uint8)).save(tmp_path / "color.png")
    result = invoke("build", tmp_path / "color.png", tmp_path / "depth.png",
                    "--camera", "realsense_d435", "--out", tmp_path / "o")
    assert_one_line_error(result, 3, "depth.png", "16-bit")


def test_all_zero_depth_is_refused(tmp_path):
    Image.fromarray(np.zeros((48, 64), np.uint16)).save(tmp_path / "depth.png")
    Image.fromarray(np.zeros((48, 64, 3), np.uint8)).save(tmp_path / "color.png")
    result = invoke("build", tmp_path / "color.png", tmp_path / "depth.png",
                    "--camera", "realsense_d435", "--out", tmp_path / "o")
    assert_one_line_error(result, 4)


def test_bad_config_key_names_valid_keys(tmp_path):
    (tmp_path / "c.toml").write_text("[scene]\ndensityy = 3\n")
    result = invoke("build", EXAMPLE / "color.png", EXAMPLE / "depth.png", "--config",
                    tmp_path / "c.toml", "--out", tmp_path / "o")
    assert_one_line_error(result, 6, "densityy", "density_kg_m3")


@pytest.mark.parametrize("option, config, fragment", [
    (("--friction", "-2"), "", "scene.friction = -2.0"),
    (("--density", "0"), "", "scene.density_kg_m3 = 0.0"),
    ((), "[scene.objects.object_01]\nfriction = -1\n", "scene.objects.object_01.friction"),
    ((), "[scene]\ntimestep_s = 0\n", "scene.timestep_s"),
    ((), "[perception]\ncompletion_voxel_m = 0\n", "perception.completion_voxel_m"),
    ((), "[perception]\nnormal_break_deg = 200\n", "perception.normal_break_deg"),
    ((), "[validation]\nmax_translation_m = -1\n", "validation.max_translation_m"),
    ((), "[mesh]\nsheet_min_area_m2 = -0.001\n", "mesh.sheet_min_area_m2"),
    ((), "[perception]\ncontainer_wall_voxels = -1\n", "perception.container_wall_voxels"),
])
def test_a_physical_number_out_of_range_is_refused_before_any_work(tmp_path, monkeypatch,
                                                                   option, config, fragment):
    """A negative friction was written into scene.xml (friction="-2") and the scene passed
    validation; a zero density failed only after perception, with exit 8; a zero voxel edge
    ended in an internal error; a negative validation bound was taken silently."""
    def no_load(*args, **kwargs):
        raise AssertionError("the inputs were loaded before the config was checked")

    monkeypatch.setattr("real2sim.io.frame.load_frame", no_load)
    args = list(option)
    if config:
        (tmp_path / "c.toml").write_text(config)
        args += ["--config", tmp_path / "c.toml"]
    result = invoke("build", EXAMPLE / "color.png", EXAMPLE / "depth.png", *args,
                    "--out", tmp_path / "o")
    assert_one_line_error(result, 6, fragment)
    assert not (tmp_path / "o").exists()


def test_existing_output_needs_overwrite(tmp_path):
    target = tmp_path / "o"
    target.mkdir()
    (target / "keep.txt").write_text("mine")
    result = invoke("build", EXAMPLE / "color.png", EXAMPLE / "depth.png", "--out", target)
    assert_one_line_error(result, 10, "--overwrite")
    assert (target / "keep.txt").read_text() == "mine"


def test_validate_unloadable_file_exits_9_with_mujoco_message(tmp_path):
    (tmp_path / "bad.xml").write_text("<mujoco><worldbody><geom type='nosuch'/></worldbody></mujoco>")
    result = invoke("validate", tmp_path / "bad.xml")
    assert_one_line_error(result, 9, "bad.xml")


def test_diff_on_unloadable_file_exits_2(tmp_path):
    (tmp_path / "bad.xml").write_text("<mujoco><worldbody><body><geom/></body>")
    result = invoke("diff", tmp_path / "bad.xml", tmp_path / "bad.xml")
    assert_one_line_error(result, 2, "bad.xml")


def test_view_without_display_says_so(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    (tmp_path / "s.xml").write_text("<mujoco/>")
    result = invoke("view", tmp_path / "s.xml")
    assert_one_line_error(result, 9, "display")


def test_missing_dataset_is_a_data_error(tmp_path):
    result = invoke("eval", tmp_path / "nodata", "--quiet")
    assert_one_line_error(result, 13, "nodata")


def test_unknown_collision_mode_lists_choices(tmp_path):
    result = invoke("build", EXAMPLE / "color.png", EXAMPLE / "depth.png", "--collision", "hull",
                    "--out", tmp_path / "o")
    assert_one_line_error(result, 6, "hull", "auto, primitive, mesh")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("flags, expected", [
    (("--backend", "geometric"), []), (("--fast",), []), ((), [])])
def test_a_build_imports_only_what_its_backend_runs(tmp_path, flags, expected):
    # No build imports torch (~2 s): the geometric backend (and --fast) runs no network and
    # the default (dreamup3d_completion) runs its net in NumPy (model/completion_numpy.py). No build imports open3d's plotly/dash viewer (native.load_open3d)
    # or the export and batch back-ends. A real build in a fresh process, so function-local
    # imports count too.
    heavy = ("torch", "dash", "plotly", "open3d.visualization", "ray", "pxr", "yourdfpy")
    config = tmp_path / "small.toml"
    cache = tmp_path / "cache"
    config.write_text(f'[input]\nmax_image_side_px = 320\n[decomposition]\ncache_dir = "{cache}"\n')
    probe = ("import sys\nfrom real2sim_cli.main import run\ncode = None\n"
             "try:\n    run()\nexcept SystemExit as exc:\n    code = exc.code\n"
             f"print(code, sorted(m for m in {heavy!r} if m in sys.modules))\n")
    result = subprocess.run(
        [sys.executable, "-c", probe, "build", str(EXAMPLE / "color.png"),
         str(EXAMPLE / "depth.png"), "--camera", str(EXAMPLE / "camera.json"),
         "--out", str(tmp_path / "out"), "--config", str(config), "--quiet", *flags],
        capture_output=True, text=True, timeout=300)
    assert result.stdout.strip().splitlines()[-1:] == [f"0 {expected}"], \
        result.stdout + result.stderr
    assert (tmp_path / "out" / "scene.xml").is_file()
