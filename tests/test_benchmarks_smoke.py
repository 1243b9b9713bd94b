"""Smoke test of benchmarks/run.py (run -> stages -> report) on one tiny synthetic scene, one
repeat, never timing, plus the pieces with arithmetic of their own: the growth fit, the gt
matching and the naive Poisson."""
from __future__ import annotations

import dataclasses
import importlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH_DIR = Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name: str):
    """benchmarks/<name>.py as the top-level module `name`, the way run.py imports its
    siblings (stages, report, naive), so the test patches the modules the command uses."""
    if str(BENCH_DIR) not in sys.path:
        sys.path.insert(0, str(BENCH_DIR))
    return importlib.import_module(name)


@pytest.fixture(scope="module")
def run_module():
    return _load("run")


@pytest.fixture(scope="module")
def stages_module():
    return _load("stages")


@pytest.fixture(scope="module")
def report_module():
    return _load("report")


def test_fit_growth_recognises_linear_and_quadratic(stages_module):
    n = [1, 2, 4, 8]
    linear = stages_module.fit_growth(n, [2.0 + 0.5 * k for k in n])
    assert linear["slope_s_per_object"] == pytest.approx(0.5)
    assert linear["intercept_s"] == pytest.approx(2.0)
    assert linear["time_ratio"] <= linear["object_ratio"]
    assert linear["exponent"] < 1.0
    quadratic = stages_module.fit_growth(n, [0.1 * k * k for k in n])
    assert quadratic["exponent"] == pytest.approx(2.0)
    assert quadratic["time_ratio"] > quadratic["object_ratio"]


def test_match_gt_takes_the_majority_gt_object(stages_module):
    labels = np.array([[1, 1, 1], [2, 2, 0]])
    gt_masks = np.array([[3, 3, 1], [0, 2, 2]])
    assert stages_module.match_gt(labels, gt_masks, 0) == 2  # gt value 3 -> object index 2
    assert stages_module.match_gt(labels, gt_masks, 1) == 1
    assert stages_module.match_gt(labels, gt_masks, 5) is None


def test_naive_poisson_closes_a_sampled_sphere():
    naive = _load("naive")
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(3000, 3))
    points = 0.05 * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    mesh = naive.reconstruct_poisson(points, camera_table=np.array([0.0, 0.0, 1.0]))
    radii = np.linalg.norm(mesh.vertices, axis=1)
    assert len(mesh.faces) > 100
    assert np.abs(mesh.vertices).max() <= 0.05 + naive.CROP_MARGIN_M + 1e-9  # the points' box
    assert np.median(radii) == pytest.approx(0.05, abs=0.004)


def tiny_config(cfg):
    """fast_config made cheaper still: the smoke test checks the stages run, not their times."""
    from real2sim.config import fast_config
    cfg = fast_config(cfg)
    return dataclasses.replace(
        cfg, decomposition=dataclasses.replace(cfg.decomposition, max_convex_hull=2,
                                               mcts_iterations=10, mcts_nodes=10),
        validation=dataclasses.replace(cfg.validation, seconds=0.2))


def test_benchmark_writes_every_stage_for_one_tiny_scene(run_module, stages_module,
                                                         report_module, tmp_path, monkeypatch):
    # One 320x240 scene of one object, built once in a tiny "fast" mode plus the warm rebuild
    # and scored with 2000 IoU samples; the naive pipeline's CoACD (defaults, tens of seconds) is cut by a 1 s timeout, which
    # exercises the timed-out path; the curve is one more scene of one object.
    monkeypatch.setattr(stages_module, "SYNTH", dataclasses.replace(stages_module.SYNTH,
                                                                    image_scale=0.5))
    monkeypatch.setitem(stages_module.MODES, "fast", tiny_config)
    monkeypatch.setattr(stages_module, "IOU_SAMPLES", 2000)  # 20000 takes ~10 s per object
    monkeypatch.setattr(stages_module, "PIXEL_SIZES", ((640, 480, 615.0), (960, 720, 615.0)))
    monkeypatch.setattr(stages_module, "PIXEL_CURVE_OBJECTS", 1)
    out, plot = tmp_path / "bench.md", tmp_path / "scaling.png"
    argv = ["--scenes", "synth", "--synth-counts", "1", "--modes", "fast", "--repeats", "1",
            "--curve", "1", "--curve-modes", "fast", "--naive-timeout", "1",
            "--checkpoint", str(tmp_path / "absent.pt"), "--work-dir", str(tmp_path / "work"),
            "--out", str(out), "--plot", str(plot)]
    out.write_text("stale tables\n" + report_module.NOTES_MARKER + "\nhand-written finding\n")
    assert run_module.main(argv) == 0
    results = json.loads((tmp_path / "work" / "results.json").read_text())
    scene = results["scenes"][0]
    assert scene["gt_objects"] == 1 and scene["modes"]["fast"]["objects"] >= 1
    stages = scene["modes"]["fast"]["stages"]
    for stage in ("load", "perception", "meshing", "decomposition", "mjcf", "validation",
                  "fidelity", "total"):
        assert stage in stages and stages[stage] >= 0.0
    assert scene["modes"]["fast"]["quality"], "no perceived object was matched to the gt one"
    assert scene["naive"]["timed_out"] == 1 and scene["naive"]["notes"]
    assert results["curve"]["fast"]["points"][0]["objects"] >= 1
    sizes = [(p["width"], p["height"]) for p in results["pixel_curve"]["points"]]
    assert sizes == [(640, 480), (960, 720)] and results["pixel_curve"]["mode"] == "fast"
    from PIL import Image
    assert Image.open(plot).size == (920, 340)
    tables = report_module.make_tables(results)
    timing = tables[0]
    for stage in report_module.STAGE_COLUMNS:
        assert stage in timing["headers"]
    assert len(timing["rows"]) == 1 and len(timing["rows"][0]) == len(timing["headers"])
    titles = [t["title"] for t in tables]
    for word in ("Stage timings", "Perception sub-stages", "Model", "Naive", "Quality",
                 "Objects curve", "Pixel curve", "Targets"):
        assert sum(word in t for t in titles) == 1, (word, titles)
    text = out.read_text()
    assert "benchmarks/run.py --scenes synth" in text
    assert "| scene | mode | gt/built |" in text
    assert "| >=" in text  # the naive row's lower bound
    assert "Load average" in text and "CPU cores" in text
    assert "stale tables" not in text and text.endswith("hand-written finding\n")


def test_naive_mjcf_loads_in_mujoco_with_one_body_per_object(tmp_path, monkeypatch):
    import mujoco
    import trimesh
    naive = _load("naive")
    monkeypatch.chdir(tmp_path)  # mesh files must resolve from the scene folder, not the cwd
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    box.apply_translation([0, 0, 0.025])
    objects = [naive.NaiveObject(None, [box, box.copy().apply_translation([0.1, 0, 0])], 0, 0),
               naive.NaiveObject(None, [], 0, 0, timed_out=True)]
    xml_path = naive.write_naive_mjcf(objects, tmp_path / "scene")
    model = mujoco.MjModel.from_xml_path(str(xml_path))
    assert model.nbody == 2  # world + the one object that has hulls
    assert model.nmesh == 2 and model.ngeom == 3


def test_startup_benchmark_splits_one_build_at_its_first_stage(tmp_path):
    startup = _load("startup")
    example = BENCH_DIR.parent / "assets" / "examples" / "tabletop"
    run = startup.build_once(example, tmp_path, workers=2, importtime=True,
                             extra_config="[input]\nmax_image_side_px = 320\n")
    assert run["stages"]["load"] > 0 and "geometry" in run["stages"]
    assert 0 < run["first_stage"] < run["wall"] and run["between_stages"] >= 0
    assert run["outside_stages"] == pytest.approx(
        run["first_stage"] + run["between_stages"] + run["after_last_stage"])
    # Every top-level module, not the top 3: on a loaded machine the CLI's own 0.1 s ranked
    # below typer's and real2sim.io.frame's (a CI run failed on the rank, not the order).
    lines = startup.import_breakdown(run["stderr"], top=1000)
    # The CLI loads before the first stage; the stage modules (perception, geometry) after it.
    before, after = lines[:lines.index(next(x for x in lines if "during the build" in x))], lines
    assert any("real2sim_cli.main" in x for x in before), lines
    assert not any("real2sim.geometry.object" in x for x in before), lines
    assert any("real2sim.perception" in x or "real2sim.geometry" in x for x in after[len(before):])
