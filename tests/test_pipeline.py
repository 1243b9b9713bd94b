"""End to end: the bundled example through `real2sim build` against its ground truth, and
determinism across processes."""
from __future__ import annotations

import filecmp
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

EXAMPLE = Path(__file__).resolve().parents[1] / "assets" / "examples" / "tabletop"


def run_build(out: Path, cache: Path, *extra: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "REAL2SIM_CACHE_DIR": str(cache), "MUJOCO_GL": "osmesa"}
    cmd = [sys.executable, "-c", "from real2sim_cli.main import run; run()", "build",
           str(EXAMPLE / "color.png"), str(EXAMPLE / "depth.png"), "--out", str(out), "--quiet",
           *extra]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)


# The default backend (no flag) and the geometric one it builds on; every test below runs on
# both. BACKEND_FLAGS[backend] are the build's extra arguments.
BACKEND_FLAGS = {"dreamup3d_completion": (), "geometric": ("--backend", "geometric")}


@pytest.fixture(scope="module", params=sorted(BACKEND_FLAGS))
def backend(request) -> str:
    return request.param


@pytest.fixture(scope="module")
def example_build(tmp_path_factory, backend) -> Path:
    root = tmp_path_factory.mktemp(f"example_{backend}")
    result = run_build(root / "scene", root / "cache", *BACKEND_FLAGS[backend])
    assert result.returncode == 0, result.stderr
    scene = json.loads((root / "scene" / "scene.json").read_text())
    assert scene["config"]["backend"] == backend
    return root / "scene"


def gt_boxes():
    from real2sim.perception.boxes import fit_min_volume_box
    gt = json.loads((EXAMPLE / "gt" / "scene.json").read_text())
    boxes = []
    for obj in gt["objects"]:
        mesh = trimesh.load(EXAMPLE / "gt" / obj["mesh"], force="mesh", process=False)
        mesh.apply_transform(np.array(obj["world_from_object"]))
        boxes.append((fit_min_volume_box(np.asarray(mesh.vertices), upright=True), obj["symmetry"]))
    return boxes


def test_example_builds_a_complete_stable_scene(example_build):
    for name in ("scene.xml", "scene.json", "timings.json", "preview.png"):
        assert (example_build / name).is_file(), name
    scene = json.loads((example_build / "scene.json").read_text())
    assert scene["validation"]["passed"], scene["validation"]
    assert scene["validation"]["warnings"] == []
    assert scene["fidelity"]["point_to_collision_mean_m"] < 0.01
    assert not list(example_build.parent.glob(".*tmp*")), "temporary folders left behind"


def test_every_gt_object_becomes_one_body_with_a_good_box(example_build):
    from real2sim.eval.boxes3d import box_iou_3d, symmetric_box_iou
    from real2sim.eval.metrics import match_objects
    from real2sim.types import OrientedBox

    scene = json.loads((example_build / "scene.json").read_text())
    camera = json.loads((EXAMPLE / "camera.json").read_text())
    gt_from_pred = np.array(camera["world_from_camera"]) @ np.linalg.inv(
        np.array(scene["world_from_camera"]))
    import mujoco
    pred = []
    for obj in scene["objects"]:
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, np.array(obj["quaternion_wxyz"]))
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rot.reshape(3, 3), obj["position"]
        pose = gt_from_pred @ pose
        pred.append(OrientedBox(pose[:3, 3], pose[:3, :3], np.array(obj["box_extents"])))
    gt = gt_boxes()
    cost = np.array([[np.linalg.norm(p.center - g.center) for g, _ in gt] for p in pred])
    match = match_objects(cost, max_cost=0.05)
    assert match.recall == 1.0 and match.precision == 1.0, cost
    ious, centre_errors = [], []
    for i, j in match.pairs:
        box, symmetry = gt[j]
        iou = symmetric_box_iou(pred[i], box) if symmetry != "none" else box_iou_3d(pred[i], box)
        ious.append(iou)
        centre_errors.append(cost[i, j])
    # Measured on this example (geometric backend): IoU 0.54, 0.59, 0.65, 0.79, 0.82 (mean
    # 0.68); centre errors 3-18 mm. The bounds keep a margin of about 0.04 IoU and 7 mm so
    # only a real regression of one box fails, not numerical noise.
    assert min(ious) >= 0.5 and np.mean(ious) >= 0.64, ious
    assert max(centre_errors) <= 0.025, centre_errors


def test_build_is_byte_identical_across_processes(example_build, backend, tmp_path):
    # A fresh cache, so the second build really recomputes the decomposition.
    result = run_build(tmp_path / "again", tmp_path / "cache", *BACKEND_FLAGS[backend])
    assert result.returncode == 0, result.stderr
    compare = filecmp.dircmp(example_build, tmp_path / "again", ignore=["timings.json"])
    files = ["scene.xml", "scene.json", "preview.png"] + [
        f"meshes/{p.name}" for p in sorted((example_build / "meshes").iterdir())]
    match, mismatch, errors = filecmp.cmpfiles(example_build, tmp_path / "again", files,
                                               shallow=False)
    assert mismatch == [] and errors == [], (mismatch, errors)
    assert compare.left_only == [] and compare.right_only == []


def test_example_matches_golden_scene(example_build, backend, golden_scene):
    golden_scene(example_build, f"example_{backend}", pos_tol=0.002, rot_tol=2.0,
                 mass_rtol=0.05)
