"""Measurement for benchmarks/run.py: the scenes, one timed build split into stages, the
repeats with fresh caches, quality against the ground truth, the naive pipeline and the
objects curve. Everything returns plain JSON-ready dicts; benchmarks/report.py renders them.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [p for p in (str(REPO), str(Path(__file__).resolve().parent)) if p not in sys.path]

import numpy as np  # noqa: E402
import trimesh  # noqa: E402
from PIL import Image  # noqa: E402

import naive  # noqa: E402
from real2sim.config import BuildConfig, fast_config  # noqa: E402
from real2sim.eval.metrics import volumetric_iou  # noqa: E402
from real2sim.geometry import decompose  # noqa: E402
from real2sim.geometry import object as geometry_object  # noqa: E402
from real2sim.geometry.quality import measure_decomposition  # noqa: E402
from real2sim.pipeline import build_scene  # noqa: E402
from real2sim.synth.config import SynthConfig  # noqa: E402
from real2sim.synth.dataset import load_scene_dir  # noqa: E402
from real2sim.synth.generate import generate_dataset  # noqa: E402

EXAMPLE = REPO / "assets" / "examples" / "tabletop"
MODES = {"default": lambda cfg: cfg, "fast": fast_config}
IOU_SAMPLES = 20000
# The synthetic scenes' generator settings: the sparse layout (exactly k objects asked; the
# clutter and bin layouts choose their own counts) seen by a 640x480 D435, one worker.
SYNTH = SynthConfig(layout="sparse", sensors=("d435",), workers=1)


@dataclass
class BenchScene:
    """Input files of one scene and its ground truth in the gt table frame.

    gt_meshes: watertight trimesh per gt object.  gt_from_cam: (4, 4).
    gt_masks: (H, W) int, k + 1 = gt object k.  requested: objects asked of the generator."""

    name: str
    color_path: Path
    depth_path: Path
    camera_path: Path
    gt_meshes: list
    gt_from_cam: np.ndarray
    gt_masks: np.ndarray
    requested: int | None = None


def load_example_scene(folder: Path = EXAMPLE) -> BenchScene:
    """The bundled example: color/depth/camera.json plus gt/ (scene.json, meshes, masks)."""
    gt = load_scene_dir(folder / "gt")
    camera = json.loads((folder / "camera.json").read_text())
    masks = np.asarray(Image.open(folder / "gt" / "masks.png")).astype(np.int32)
    return BenchScene("example", folder / "color.png", folder / "depth.png",
                      folder / "camera.json", [o.mesh_world() for o in gt.objects],
                      np.asarray(camera["world_from_camera"], float), masks)


# Image sizes of the pixel curve: width, height and the focal length as SynthConfig.fx reads
# it (pixels at 640x480; the generator scales it by width / 640). 1280x720 gets the D435's
# wider 1280x720 field (fx 920 at that size), so the 16:9 frame still holds the scene.
PIXEL_SIZES = ((640, 480, 615.0), (960, 720, 615.0), (1280, 720, 460.0))
PIXEL_CURVE_OBJECTS = 5


def make_synth_scenes(root: Path, counts: list[int], seed: int, tag: str,
                      synth: SynthConfig = SYNTH) -> list[BenchScene]:
    """One generated scene of exactly k objects per k (the generator may drop objects that
    fall off the table; BenchScene.gt_meshes has what it kept)."""
    scenes = []
    for k in counts:
        data = generate_dataset(root / f"{tag}_k{k:02d}", 1, 1, seed,
                                dataclasses.replace(synth, min_objects=k, max_objects=k),
                                overwrite=True)
        scene = load_scene_dir(data / "scene_00000")
        view = scene.views[0]
        scenes.append(BenchScene(f"{tag}_k{k:02d}", view.color_path, view.depth_path,
                                 view.camera_path, [o.mesh_world() for o in scene.objects],
                                 np.asarray(view.world_from_cam, float), view.masks, k))
    return scenes


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and its reaped children (the decomposition
    pool's workers live on between builds, so their CoACD CPU is not in it)."""
    import resource
    return sum(u.ru_utime + u.ru_stime for u in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


class GeometrySplit:
    """Times meshing and decomposition inside the pipeline's `geometry` stage by wrapping
    real2sim.geometry.object's build_visual_mesh and DecompositionBatch.results. CoACD starts
    on an object while the next is meshed, so "decomposition" is the wait for the jobs still
    running after the last object is meshed, and decomposition_cpu this process's CPU in it
    (cpu_seconds: the pool's workers are not counted)."""

    TIMED = ((geometry_object, "build_visual_mesh", "meshing"),
             (decompose.DecompositionBatch, "results", "decomposition"))

    def __enter__(self):
        self.seconds = {stage: 0.0 for _, _, stage in self.TIMED}
        self.seconds["decomposition_cpu"] = 0.0
        self._saved = [(owner, name, getattr(owner, name)) for owner, name, _ in self.TIMED]
        for (owner, name, stage), (_, _, func) in zip(self.TIMED, self._saved):
            setattr(owner, name, self._timed(func, stage))
        return self

    def _timed(self, func, stage):
        def wrapper(*args, **kwargs):
            start, cpu = time.perf_counter(), cpu_seconds()
            try:
                return func(*args, **kwargs)
            finally:
                self.seconds[stage] += time.perf_counter() - start
                if stage == "decomposition":
                    self.seconds["decomposition_cpu"] += cpu_seconds() - cpu
        return wrapper

    def __exit__(self, *exc):
        for owner, name, func in self._saved:
            setattr(owner, name, func)


def time_build(scene: BenchScene, cfg: BuildConfig, work_dir: Path, cache_dir: Path):
    """One `build_scene` from files with decompositions cached in cache_dir;
    returns (BuildResult, {stage: seconds}, hull fallback count)."""
    cfg = dataclasses.replace(cfg, decomposition=dataclasses.replace(
        cfg.decomposition, cache_dir=str(cache_dir)))
    with GeometrySplit() as split:
        start, cpu = time.perf_counter(), cpu_seconds()
        result = build_scene(scene.color_path, scene.depth_path, work_dir / "out" / scene.name,
                             cfg, camera=str(scene.camera_path), overwrite=True)
        total, total_cpu = time.perf_counter() - start, cpu_seconds() - cpu
    t = result.timings_s
    stages = {k: float(v) for k, v in t.items() if k.startswith("perception.")}
    stages.update({k: float(t.get(k, 0.0)) for k in
                   ("load", "perception", "mjcf", "validation", "render", "fidelity",
                    "preview")})
    stages.update(split.seconds)
    stages["mass"] = max(0.0, t["geometry"] - split.seconds["meshing"]
                         - split.seconds["decomposition"])
    stages["total"] = total
    stages["total_cpu"] = total_cpu
    fallbacks = sum("hull_fallback" in o.flags for o in result.objects)
    return result, stages, fallbacks


def time_model(scene: BenchScene, checkpoint: Path, repeats: int) -> dict | None:
    """Median dreamup3d forward and perception seconds on the scene (after one warm-up
    call that loads the checkpoint); None without a checkpoint."""
    if not checkpoint.is_file():
        return None
    from real2sim.io.frame import load_frame
    from real2sim.pipeline import resolve_backend
    cfg = BuildConfig(backend="dreamup3d")
    cfg = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, checkpoint=str(checkpoint)))
    frame = load_frame(scene.color_path, scene.depth_path, str(scene.camera_path), None, cfg.input)
    perceive = resolve_backend("dreamup3d")
    perceive(frame, cfg)
    runs = [perceive(frame, cfg).timings_s for _ in range(repeats)]
    return {"forward": statistics.median(r["forward"] for r in runs),
            "perception": statistics.median(r["total"] for r in runs)}


def match_gt(labels: np.ndarray, gt_masks: np.ndarray, k: int) -> int | None:
    """The gt object whose mask covers most pixels of perceived object k, or None."""
    ids = gt_masks[labels == k + 1]
    ids = ids[ids > 0]
    return int(np.bincount(ids).argmax()) - 1 if len(ids) else None


def score_parts(parts_gt: list, gt_mesh: trimesh.Trimesh, own_mesh, seed: int) -> dict:
    """Quality of convex parts (gt table frame) against the gt mesh and their own mesh."""
    parts_gt = [p for p in parts_gt if len(p.faces)]
    if not parts_gt:
        return {"iou_gt": 0.0, "volume_gt": 0.0, "volume_mesh": None, "iou_mesh": None, "parts": 0}
    row = {"iou_gt": volumetric_iou(parts_gt, gt_mesh, IOU_SAMPLES, seed, convex_parts_a=True),
           "volume_gt": sum(p.volume for p in parts_gt) / gt_mesh.volume,
           "volume_mesh": None, "iou_mesh": None, "parts": len(parts_gt)}
    if own_mesh is not None and own_mesh.is_watertight and own_mesh.volume > 0:
        q = measure_decomposition(own_mesh, parts_gt, IOU_SAMPLES, seed)
        row.update(volume_mesh=q["volume_ratio"], iou_mesh=q["iou"])
    return row


def score_build(scene: BenchScene, result) -> list[dict]:
    """Per perceived object: score_parts of our collision parts (own mesh = visual)."""
    gt_from_pred = scene.gt_from_cam @ np.linalg.inv(result.perception.table.table_from_cam)
    rows = []
    for k, obj in enumerate(result.objects):
        g = match_gt(result.perception.labels, scene.gt_masks, k)
        if g is None:
            continue
        gt_from_body = gt_from_pred @ np.asarray(obj.table_from_body, float)
        parts = [p.copy().apply_transform(gt_from_body) for p in obj.geometry.collision_parts]
        visual = obj.geometry.visual.copy().apply_transform(gt_from_body)
        rows.append(score_parts(parts, scene.gt_meshes[g], visual, seed=k))
    return rows


def score_naive(scene: BenchScene, perception, result: naive.NaiveResult) -> list[dict]:
    """Per perceived object: score_parts of the naive hulls (own mesh = Poisson mesh)."""
    gt_from_pred = scene.gt_from_cam @ np.linalg.inv(perception.table.table_from_cam)
    rows = []
    for k, obj in enumerate(result.objects):
        g = match_gt(perception.labels, scene.gt_masks, k)
        if g is None or obj.timed_out:
            continue
        parts = [p.copy().apply_transform(gt_from_pred) for p in obj.parts]
        mesh = obj.mesh.copy().apply_transform(gt_from_pred) if obj.mesh is not None else None
        rows.append(score_parts(parts, scene.gt_meshes[g], mesh, seed=k))
    return rows


def median_stages(runs: list[dict]) -> dict:
    return {k: statistics.median(r[k] for r in runs) for k in runs[0]}


def time_repeats(scene: BenchScene, cfg: BuildConfig, repeats: int, budget_s: float,
                 work_dir: Path, log, label: str, warm: bool = True):
    """Up to `repeats` builds, each with a fresh cache, stopping early once `budget_s` seconds
    are spent (at least one build); then one rebuild on the last run's warm cache.
    Returns (first BuildResult, [stages per run], warm stages, max hull fallbacks)."""
    runs, fallbacks, spent, first = [], 0, 0.0, None
    while len(runs) < repeats and (not runs or spent < budget_s):
        if runs:
            shutil.rmtree(cache, ignore_errors=True)
        cache = Path(tempfile.mkdtemp(dir=work_dir, prefix="cache-"))
        result, stages, fb = time_build(scene, cfg, work_dir, cache)
        first = first or result
        runs.append(stages)
        fallbacks, spent = max(fallbacks, fb), spent + stages["total"]
        log(f"{label} run {len(runs)}: {len(result.objects)} objects, {stages['total']:.1f} s")
    warm_stages = time_build(scene, cfg, work_dir, cache)[1] if warm else None
    shutil.rmtree(cache, ignore_errors=True)
    return first, runs, warm_stages, fallbacks


def bench_scene(scene: BenchScene, args: argparse.Namespace, log) -> dict:
    """All modes of one scene (+ warm rebuild, quality, naive on the first mode's perception)."""
    record = {"scene": scene.name, "requested": scene.requested,
              "gt_objects": len(scene.gt_meshes), "modes": {}}
    for mode in args.modes:
        first, runs, warm, fallbacks = time_repeats(
            scene, MODES[mode](BuildConfig()), args.repeats, args.budget, args.work_dir, log,
            f"{scene.name} {mode}")
        record["modes"][mode] = {"stages": median_stages(runs), "warm_total": warm["total"],
                                 "runs": runs, "objects": len(first.objects),
                                 "hull_fallbacks": fallbacks,
                                 "quality": score_build(scene, first)}
        if mode == args.modes[0]:
            perception = first.perception
    if args.naive_timeout > 0 and ("all" in args.naive_scenes or scene.name in args.naive_scenes):
        log(f"{scene.name} naive pipeline ({len(perception.objects)} objects)")
        out = naive.run_naive_pipeline(perception, args.work_dir / "naive" / scene.name,
                                       args.naive_timeout)
        record["naive"] = {"stages": out.timings_s, "notes": out.notes,
                           "timed_out": sum(o.timed_out for o in out.objects),
                           "parts": sum(len(o.parts) for o in out.objects),
                           "quality": score_naive(scene, perception, out)}
    return record


def fit_growth(objects: list[int], seconds: list[float]) -> dict:
    """Least-squares line t = a + b n, the log-log exponent p of t ~ n^p, and
    t(n_max) / t(n_min) against n_max / n_min (linear growth: ratio <= n ratio, p <= 1)."""
    n, t = np.asarray(objects, float), np.asarray(seconds, float)
    if len(np.unique(n[n > 0])) < 2:
        return None  # a line needs two different object counts
    slope, intercept = np.polyfit(n, t, 1)
    keep = (n > 0) & (t > 0)
    exponent = float(np.polyfit(np.log(n[keep]), np.log(t[keep]), 1)[0])
    lo, hi = int(np.argmin(n)), int(np.argmax(n))
    return {"slope_s_per_object": float(slope), "intercept_s": float(intercept),
            "exponent": exponent, "time_ratio": float(t[hi] / t[lo]),
            "object_ratio": float(n[hi] / n[lo])}


def bench_pixel_curve(args: argparse.Namespace, log) -> dict:
    """Build time against image size: one PIXEL_CURVE_OBJECTS-object scene (same seed, a
    custom sensor of each PIXEL_SIZES size) in the first curve mode; a line t = a + b
    megapixels."""
    mode = args.curve_modes[0]
    points = []
    for width, height, focal in PIXEL_SIZES:
        synth = dataclasses.replace(SYNTH, sensors=("custom",), width=width, height=height,
                                    fx=focal, fy=focal)
        scene, = make_synth_scenes(args.work_dir / "data", [PIXEL_CURVE_OBJECTS],
                                   args.seed + 2, f"pixels_{width}x{height}", synth)
        first, runs, _, _ = time_repeats(scene, MODES[mode](BuildConfig()), args.curve_repeats,
                                         args.budget, args.work_dir, log,
                                         f"pixels {mode} {width}x{height}", warm=False)
        points.append({"width": width, "height": height, "megapixels": width * height / 1e6,
                       "objects": len(first.objects), "runs": len(runs),
                       "stages": median_stages(runs)})
    mp = [p["megapixels"] for p in points]
    totals = [p["stages"]["total"] for p in points]
    slope, intercept = np.polyfit(mp, totals, 1)
    return {"mode": mode, "points": points, "slope_s_per_megapixel": float(slope),
            "intercept_s": float(intercept),
            "time_ratio": totals[-1] / totals[0], "pixel_ratio": mp[-1] / mp[0]}


def bench_curve(args: argparse.Namespace, log) -> dict:
    """Build time against number of objects for each curve mode, and fit_growth of each."""
    scenes = make_synth_scenes(args.work_dir / "data", args.curve, args.seed + 1, "curve")
    curve = {}
    for mode in args.curve_modes:
        points = []
        for scene in scenes:
            first, runs, _, fallbacks = time_repeats(
                scene, MODES[mode](BuildConfig()), args.curve_repeats, args.budget,
                args.work_dir, log, f"curve {mode} k={scene.requested}", warm=False)
            points.append({"requested": scene.requested, "gt_objects": len(scene.gt_meshes),
                           "objects": len(first.objects), "hull_fallbacks": fallbacks,
                           "runs": len(runs), "stages": median_stages(runs)})
        fit = fit_growth([p["objects"] for p in points], [p["stages"]["total"] for p in points])
        curve[mode] = {"points": points, "fit": fit}
    return curve
