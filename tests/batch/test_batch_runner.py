"""A batch of four captures, one corrupt, through `real2sim batch` on one Ray shared by this
module (a Ray start costs seconds), then resumed after a simulated crash on the process pool.

Ray starts before the CoACD cache folder is chosen (REAL2SIM_CACHE_DIR set afterwards), so
its workers' environment does not name the cache: the entries they write can only be there
because the batch handed its one cache folder to every task.
"""
from __future__ import annotations

import csv
import json
import logging
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from typer.testing import CliRunner

from real2sim_cli import batch_commands  # noqa: F401  registers batch
from real2sim_cli.main import app
from real2sim.batch.inputs import discover_captures
from real2sim.batch.runner import BatchOptions, run_batch
from real2sim.errors import BatchFailed, InputFileError

NAMES = ["a_table", "b_corrupt", "c_table", "d_table"]
GOOD = ["a_table", "c_table", "d_table"]


@pytest.fixture(scope="module")
def ray_module():
    import ray
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             logging_level=logging.WARNING, object_store_memory=256 * 2**20)
    try:
        yield ray
    finally:
        ray.shutdown()
    assert not ray.is_initialized()


def _invoke_batch(*args) -> object:
    return CliRunner().invoke(app, ["batch", *[str(a) for a in args]])


@pytest.fixture(scope="module")
def cache_env(ray_module, tmp_path_factory):
    """REAL2SIM_CACHE_DIR for this module, set after Ray started."""
    cache = tmp_path_factory.mktemp("coacd")
    previous = os.environ.get("REAL2SIM_CACHE_DIR")
    os.environ["REAL2SIM_CACHE_DIR"] = str(cache)
    yield cache
    if previous is None:
        del os.environ["REAL2SIM_CACHE_DIR"]
    else:
        os.environ["REAL2SIM_CACHE_DIR"] = previous


@pytest.fixture(scope="module")
def first_batch(cache_env, tmp_path_factory, make_capture, small_config):
    """`real2sim batch IN --out OUT --fast --config small.toml --workers 2` on four captures;
    b_corrupt's depth file is not a PNG. Returns (IN, OUT, the CLI result)."""
    root = tmp_path_factory.mktemp("batch")
    for name in NAMES:
        make_capture(root / "in" / name, corrupt=name == "b_corrupt")
    result = _invoke_batch(root / "in", "--out", root / "out", "--fast", "--config",
                           small_config, "--workers", 2)
    return root / "in", root / "out", result


def _rows(out: Path) -> dict[str, dict]:
    with open(out / "batch.csv", newline="") as handle:
        return {row["name"]: row for row in csv.DictReader(handle)}


def _copy_output(out: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    return copy


def test_three_scenes_and_one_recorded_failure(first_batch, cache_env):
    _, out, result = first_batch
    assert result.exit_code == BatchFailed.exit_code == 14, result.output
    assert "Traceback" not in result.output
    assert "failed b_corrupt (exit 3)" in result.output
    assert "error: 1 of 4 captures failed (first: b_corrupt, exit 3)" in result.output
    assert sorted(p.name for p in out.iterdir()) == sorted(["batch.csv", "batch.json", *GOOD])
    rows = _rows(out)
    assert list(rows) == NAMES  # sorted by capture name
    for name in GOOD:
        row = rows[name]
        assert (row["status"], row["objects"], row["validation"], row["exit_code"],
                row["error"]) == ("ok", "5", "passed", "0", "")
        assert (out / name / "scene.xml").is_file()
    bad = rows["b_corrupt"]
    assert (bad["status"], bad["exit_code"], bad["objects"]) == ("failed", "3", "")
    assert "b_corrupt/depth.png" in bad["error"] and "cannot decode depth" in bad["error"]
    summary = json.loads((out / "batch.json").read_text())["summary"]
    assert {k: summary[k] for k in ("total", "ok", "failed", "skipped", "interrupted",
                                    "backend", "workers")} == {
        "total": 4, "ok": 3, "failed": 1, "skipped": 0, "interrupted": False,
        "backend": "ray", "workers": 2}
    assert list(cache_env.glob("*.npz")), "the workers did not use the batch's CoACD cache"


def test_a_batch_scene_is_byte_identical_to_real2sim_build(first_batch, small_cfg, tmp_path,
                                                           scene_bytes):
    from real2sim.pipeline import build_scene
    inp, out, _ = first_batch
    build_scene(inp / "a_table" / "color.png", inp / "a_table" / "depth.png",
                tmp_path / "a_table", small_cfg, camera=str(inp / "a_table" / "camera.json"))
    assert scene_bytes(tmp_path / "a_table", timings=False) == scene_bytes(
        out / "a_table", timings=False)


def _dead_pid() -> int:
    process = subprocess.Popen(["true"])
    process.wait()
    return process.pid


def test_resume_after_a_crash_skips_finished_scenes_untouched(first_batch, tmp_path,
                                                              small_config, scene_bytes):
    inp, first_out, _ = first_batch
    out = _copy_output(first_out, tmp_path)
    before = scene_bytes(out / "a_table")
    # A crash mid-build leaves the build's hidden temp folder and no c_table; d_table lost its
    # scene.json (not a complete scene, so it is built again).
    shutil.rmtree(out / "c_table")
    stale = out / f".c_table.tmp-{_dead_pid()}"
    shutil.copytree(first_out / "c_table", stale)
    (stale / "scene.json").unlink()
    (out / "d_table" / "scene.json").unlink()
    mtime_a = (out / "a_table" / "scene.json").stat().st_mtime_ns

    result = _invoke_batch(inp, "--out", out, "--fast", "--config", small_config,
                           "--workers", 2, "--backend", "processes", "--quiet")
    assert result.exit_code == 14, result.output
    rows = _rows(out)
    assert {name: rows[name]["status"] for name in NAMES} == {
        "a_table": "skipped", "b_corrupt": "failed", "c_table": "ok", "d_table": "ok"}
    assert (rows["a_table"]["objects"], rows["a_table"]["validation"]) == ("5", "passed")
    assert scene_bytes(out / "a_table") == before  # timings.json included
    assert (out / "a_table" / "scene.json").stat().st_mtime_ns == mtime_a
    for name in ("c_table", "d_table"):  # rebuilt by another backend: the same bytes
        assert scene_bytes(out / name, timings=False) == scene_bytes(first_out / name,
                                                                     timings=False)
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]


def test_fixing_the_failed_capture_then_rerunning_exits_0(first_batch, tmp_path, ray_module,
                                                          small_cfg, small_config):
    inp, first_out, _ = first_batch
    fixed_in = tmp_path / "in"
    shutil.copytree(inp, fixed_in)
    shutil.copyfile(inp / "a_table" / "depth.png", fixed_in / "b_corrupt" / "depth.png")
    out = _copy_output(first_out, tmp_path)
    summary = run_batch(discover_captures(fixed_in), out, small_cfg, BatchOptions(workers=2))
    assert (summary["ok"], summary["skipped"], summary["failed"]) == (1, 3, 0)
    assert ray_module.is_initialized()  # the caller's Ray is left running
    result = _invoke_batch(fixed_in, "--out", out, "--fast", "--config", small_config,
                           "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["skipped"] == 4


def test_bad_input_and_options_fail_before_any_build(tmp_path, make_capture):
    make_capture(tmp_path / "in" / "a")
    result = _invoke_batch(tmp_path / "nothing", "--out", tmp_path / "out")
    assert result.exit_code == InputFileError.exit_code and "no such folder" in result.output
    result = _invoke_batch(tmp_path / "in", "--out", tmp_path / "out", "--backend", "geometric")
    assert result.exit_code == 6 and "--build-backend" in result.output
    result = _invoke_batch(tmp_path / "in", "--out", tmp_path / "out", "--task-memory", 1e6)
    assert result.exit_code == 6 and "lower --task-memory" in result.output
    assert not (tmp_path / "out" / "a").exists()
