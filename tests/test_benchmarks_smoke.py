"""Smoke test of benchmarks/run.py on one tiny synthetic scene, one repeat (never timing),
plus the two pieces with arithmetic of their own: the growth fit and the naive Poisson."""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH_DIR = Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name: str):
    sys.path.insert(0, str(BENCH_DIR))  # run.py imports naive as a top-level module
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH_DIR / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while being built
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def run_module():
    return _load("run")


def test_fit_growth_recognises_linear_and_quadratic(run_module):
    n = [1, 2, 4, 8]
    linear = run_module.fit_growth(n, [2.0 + 0.5 * k for k in n])
    assert linear["slope_s_per_object"] == pytest.approx(0.5)
    assert linear["intercept_s"] == pytest.approx(2.0)
    assert linear["time_ratio"] <= linear["object_ratio"]
    assert linear["exponent"] < 1.0
    quadratic = run_module.fit_growth(n, [0.1 * k * k for k in n])
    assert quadratic["exponent"] == pytest.approx(2.0)
    assert quadratic["time_ratio"] > quadratic["object_ratio"]


def test_match_gt_takes_the_majority_gt_object(run_module):
    labels = np.array([[1, 1, 1], [2, 2, 0]])
    gt_masks = np.array([[3, 3, 1], [0, 2, 2]])
    assert run_module.match_gt(labels, gt_masks, 0) == 2  # gt value 3 -> object index 2
    assert run_module.match_gt(labels, gt_masks, 1) == 1
    assert run_module.match_gt(labels, gt_masks, 5) is None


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


def test_benchmark_writes_every_stage_for_one_tiny_scene(run_module, tmp_path):
    out = tmp_path / "bench.md"
    argv = ["--scenes", "synth", "--synth-counts", "1", "--modes", "fast", "--repeats", "1",
            "--curve", "1", "--curve-modes", "fast", "--naive-timeout", "30",
            "--checkpoint", str(tmp_path / "absent.pt"), "--work-dir", str(tmp_path / "work"),
            "--out", str(out)]
    out.write_text("stale tables\n" + run_module.NOTES_MARKER + "\nhand-written finding\n")
    assert run_module.main(argv) == 0
    results = json.loads((tmp_path / "work" / "results.json").read_text())
    stages = results["scenes"][0]["modes"]["fast"]["stages"]
    for stage in ("load", "perception", "meshing", "decomposition", "mjcf", "validation",
                  "fidelity", "total"):
        assert stage in stages and stages[stage] >= 0.0
    tables = run_module.make_tables(results)
    timing = tables[0]
    for stage in run_module.STAGE_COLUMNS:
        assert stage in timing["headers"]
    assert len(timing["rows"]) == 1 and len(timing["rows"][0]) == len(timing["headers"])
    titles = " ".join(t["title"] for t in tables)
    for word in ("Naive", "Quality", "curve", "Targets", "Model"):
        assert word in titles
    assert "naive" in results["scenes"][0]
    text = out.read_text()
    assert "benchmarks/run.py --scenes synth" in text
    assert "| scene | mode | gt/built |" in text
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
