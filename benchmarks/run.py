"""Time the whole build stage by stage, against the naive pipeline, and the 1-to-12 curve.

    .venv/bin/python benchmarks/run.py [--repeats 3] [--scenes example,synth] [--out docs/benchmarks.md]
    make bench                                          # the same with the defaults

Scenes: the bundled example (assets/examples/tabletop) and seeded synthetic scenes with
exactly k objects each (--synth-counts, default 2,3,5,8), generated with generate_dataset
into --work-dir (1 view, 640x480). Every build runs in `default` and `--fast` mode, each with
a fresh empty decomposition cache (DecompositionConfig.cache_dir) so the cache never hides
CoACD; after the repeats one rebuild reuses the last cache ("warm"). Stages: load,
perception (and its sub-stages), model (dreamup3d forward, when the checkpoint exists),
meshing and decomposition (the pipeline's `geometry` stage split by timing
real2sim.geometry.object's build_visual_mesh and decompose_many as the build calls them),
mjcf, validation, fidelity, preview. Medians over --repeats.

The naive pipeline (benchmarks/naive.py) runs on the same perception result; both are scored
against the ground-truth meshes (volume IoU of the collision parts, part volume / gt volume)
and against their own mesh (hull excess = part volume / mesh volume, geometry/quality.py).
The curve builds scenes of k = 1, 2, 4, 6, 8, 10, 12 objects and fits time against the
number of objects built. Writes --out (markdown) and <work-dir>/results.json.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(Path(__file__).resolve().parent)]

import numpy as np  # noqa: E402
import trimesh  # noqa: E402
from PIL import Image  # noqa: E402

import naive  # noqa: E402
from real2sim.config import BuildConfig, fast_config  # noqa: E402
from real2sim.eval.metrics import volumetric_iou  # noqa: E402
from real2sim.geometry import object as geometry_object  # noqa: E402
from real2sim.geometry.quality import measure_decomposition  # noqa: E402
from real2sim.pipeline import build_scene  # noqa: E402
from real2sim.synth.config import SynthConfig  # noqa: E402
from real2sim.synth.dataset import load_scene_dir  # noqa: E402
from real2sim.synth.generate import generate_dataset  # noqa: E402

EXAMPLE = REPO / "assets" / "examples" / "tabletop"
MODES = {"default": lambda cfg: cfg, "fast": fast_config}
IOU_SAMPLES = 20000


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


def make_synth_scenes(root: Path, counts: list[int], seed: int, tag: str) -> list[BenchScene]:
    """One generated scene of exactly k objects per k (the generator may drop objects that
    fall off the table; BenchScene.gt_meshes has what it kept)."""
    scenes = []
    for k in counts:
        data = generate_dataset(root / f"{tag}_k{k:02d}", 1, 1, seed,
                                SynthConfig(min_objects=k, max_objects=k, workers=1),
                                overwrite=True)
        scene = load_scene_dir(data / "scene_00000")
        view = scene.views[0]
        scenes.append(BenchScene(f"{tag}_k{k:02d}", view.color_path, view.depth_path,
                                 view.camera_path, [o.mesh_world() for o in scene.objects],
                                 np.asarray(view.world_from_cam, float), view.masks, k))
    return scenes


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and its reaped children (the decomposition
    pool's workers are joined when decompose_many returns, so they count)."""
    import resource
    return sum(u.ru_utime + u.ru_stime for u in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


class GeometrySplit:
    """Times meshing and decomposition inside the pipeline's `geometry` stage by wrapping the
    two functions build_objects_geometry calls (real2sim.geometry.object's globals)."""

    NAMES = {"build_visual_mesh": "meshing", "decompose_many": "decomposition"}

    def __enter__(self):
        self.seconds = {stage: 0.0 for stage in self.NAMES.values()}
        self.seconds["decomposition_cpu"] = 0.0
        self._saved = {name: getattr(geometry_object, name) for name in self.NAMES}
        for name, stage in self.NAMES.items():
            setattr(geometry_object, name, self._timed(self._saved[name], stage))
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
        for name, func in self._saved.items():
            setattr(geometry_object, name, func)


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
                   ("load", "perception", "mjcf", "validation", "fidelity", "preview")})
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


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ints = lambda text: [int(v) for v in text.split(",") if v.strip()]  # noqa: E731
    words = lambda text: [v.strip() for v in text.split(",") if v.strip()]  # noqa: E731
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=3, help="builds per scene and mode (median)")
    p.add_argument("--scenes", type=words, default=["example", "synth"],
                   help="comma list of: example, synth")
    p.add_argument("--synth-counts", type=ints, default=[2, 3, 5, 8],
                   help="objects per synthetic scene (one scene each)")
    p.add_argument("--modes", type=words, default=["default", "fast"], help="default, fast")
    p.add_argument("--curve", type=ints, default=[1, 2, 4, 6, 8, 10, 12],
                   help="object counts of the curve; empty string skips it")
    p.add_argument("--curve-modes", type=words, default=["default", "fast"])
    p.add_argument("--curve-repeats", type=int, default=1)
    p.add_argument("--budget", type=float, default=120.0,
                   help="seconds per scene and mode after which no further repeat starts")
    p.add_argument("--naive-timeout", type=float, default=300.0,
                   help="seconds per object for the naive pipeline; 0 skips it")
    p.add_argument("--naive-scenes", type=words, default=["all"],
                   help="scenes the naive pipeline runs on: all, or names (example, synth_k05)")
    p.add_argument("--checkpoint", type=Path, default=REPO / BuildConfig().model.checkpoint,
                   help="dreamup3d checkpoint for the model row (skipped when absent)")
    p.add_argument("--seed", type=int, default=1, help="synthetic scenes' seed (curve: seed+1)")
    p.add_argument("--work-dir", type=Path, default=REPO / "build" / "bench")
    p.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks.md")
    args = p.parse_args(argv)
    bad = [m for m in args.modes + args.curve_modes if m not in MODES]
    unknown = [s for s in args.scenes if s not in ("example", "synth")]
    if bad or unknown or args.repeats < 1 or args.curve_repeats < 1:
        p.error(f"unknown modes {bad} or scenes {unknown} (modes: default, fast; scenes: "
                "example, synth) or repeats < 1")
    return args


def run_benchmarks(args: argparse.Namespace, argv: list[str], log=print) -> dict:
    """Everything the command measures, as one JSON-ready dict (also written to
    <work-dir>/results.json and rendered into args.out)."""
    args.work_dir.mkdir(parents=True, exist_ok=True)
    results = {"machine": describe_machine(), "command": command_line(argv),
               "args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
               "load_start": list(os.getloadavg())}
    scenes = [load_example_scene()] if "example" in args.scenes else []
    if "synth" in args.scenes:
        scenes += make_synth_scenes(args.work_dir / "data", args.synth_counts, args.seed, "synth")
    results["scenes"] = [bench_scene(s, args, log) for s in scenes]
    model = [(s.name, time_model(s, args.checkpoint, args.repeats)) for s in scenes]
    results["model"] = {name: m for name, m in model if m is not None}
    results["model_checkpoint"] = str(args.checkpoint) if results["model"] else None
    results["curve"] = bench_curve(args, log) if args.curve else {}
    results["load_end"] = list(os.getloadavg())
    (args.work_dir / "results.json").write_text(json.dumps(results, indent=1, default=float))
    return results


# ---- report: machine, tables, markdown -------------------------------------------------

STAGE_COLUMNS = ("load", "perception", "meshing", "decomposition", "mass", "mjcf", "validation",
                 "fidelity", "preview", "total", "decomposition_cpu", "total_cpu")
SUB_STAGES = ("backproject", "denoise", "plane", "segment", "boxes", "completion", "labels")
LOAD_WARNING = 1.5  # 1-minute load above this on 2 cores: the figures are pessimistic
NOTES_MARKER = "<!-- hand-written notes below: kept when benchmarks/run.py rewrites this file -->"


def log(message: str) -> None:
    from rich.console import Console
    Console(stderr=True).print(f"[dim]bench[/dim] {message}", highlight=False)


def describe_machine() -> dict:
    """nproc, CPU model, versions, OMP_NUM_THREADS and the git revision (no timestamps)."""
    import platform
    import subprocess
    from importlib.metadata import PackageNotFoundError, version
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for package in ("coacd", "open3d", "mujoco", "trimesh", "torch"):
        try:
            versions[package] = version(package)
        except PackageNotFoundError:
            versions[package] = "absent"

    def git(*words):
        try:
            return subprocess.run(["git", *words], cwd=REPO, capture_output=True, text=True,
                                  timeout=10).stdout
        except (OSError, subprocess.SubprocessError):
            return ""
    dirty = [line[3:] for line in git("status", "--porcelain", "--", "real2sim").splitlines()
             if len(line) > 3]
    return {"nproc": os.cpu_count(), "cpu": cpu, "python": platform.python_version(),
            "versions": versions, "omp_num_threads": os.environ.get("OMP_NUM_THREADS", "unset"),
            "git": git("rev-parse", "--short", "HEAD").strip(), "dirty": dirty}


def command_line(argv: list[str]) -> str:
    return " ".join([".venv/bin/python", "benchmarks/run.py", *argv])


def fmt(value, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def summarise_quality(rows: list[dict]) -> list[str]:
    """objects, parts, mean/min IoU with gt, mean part/gt volume, mean part/mesh volume, mean
    IoU with own mesh, objects within the target (|ratio - 1| <= 0.1 and IoU >= 0.9)."""
    if not rows:
        return ["0"] + ["-"] * 7
    mean = lambda key: (float(np.mean([r[key] for r in rows if r[key] is not None]))  # noqa: E731
                        if any(r[key] is not None for r in rows) else None)
    ok = [r for r in rows if r["volume_mesh"] is not None
          and abs(r["volume_mesh"] - 1) <= 0.1 and r["iou_mesh"] >= 0.9]
    measured = sum(r["volume_mesh"] is not None for r in rows)
    return [str(len(rows)), str(sum(r["parts"] for r in rows)), fmt(mean("iou_gt")),
            fmt(min(r["iou_gt"] for r in rows)), fmt(mean("volume_gt")),
            fmt(mean("volume_mesh"), 3), fmt(mean("iou_mesh"), 3), f"{len(ok)}/{measured}"]


def make_tables(results: dict) -> list[dict]:
    """Tables as {"title", "headers", "rows", "notes"} (strings), shared by rich and markdown."""
    tables, scenes = [], results["scenes"]
    rows = []
    for s in scenes:
        for mode, m in s["modes"].items():
            st = m["stages"]
            rows.append([s["scene"], mode, f"{s['gt_objects']}/{m['objects']}", str(len(m["runs"]))]
                        + [fmt(st.get(c)) for c in STAGE_COLUMNS]
                        + [fmt(m["warm_total"]), str(m["hull_fallbacks"])])
    tables.append({"title": "Stage timings, seconds (median of the runs, fresh cache each)",
                   "headers": ["scene", "mode", "gt/built", "runs"] + list(STAGE_COLUMNS)
                   + ["warm total", "hull fallbacks"], "rows": rows})
    first = lambda s: next(iter(s["modes"].values()))  # noqa: E731
    tables.append({"title": "Perception sub-stages, seconds (first mode, median)",
                   "headers": ["scene"] + list(SUB_STAGES),
                   "rows": [[s["scene"]] + [fmt(first(s)["stages"].get(f"perception.{k}"), 3)
                                            for k in SUB_STAGES] for s in scenes]})
    model_rows = [[name, fmt(m["forward"], 3), fmt(m["perception"], 3)]
                  for name, m in results["model"].items()]
    tables.append({"title": "Model: dreamup3d backend, seconds (median)",
                   "headers": ["scene", "forward", "perception total"], "rows": model_rows,
                   "notes": [] if model_rows else [
                       f"not measured: no checkpoint at {results['args']['checkpoint']}"]})
    naive_rows, quality_rows = [], []
    for s in scenes:
        for mode, m in s["modes"].items():
            quality_rows.append([s["scene"], f"ours {mode}"] + summarise_quality(m["quality"]))
        if "naive" not in s:
            continue
        ours = first(s)["stages"]
        nv = s["naive"]["stages"]
        ours_geo = ours["meshing"] + ours["decomposition"] + ours["mass"] + ours["mjcf"]
        naive_geo = nv["meshing"] + nv["decomposition"] + nv["mjcf"]
        naive_total = ours["load"] + ours["perception"] + naive_geo
        bound = ">=" if s["naive"]["timed_out"] else ""
        cpu_ratio = nv["decomposition_cpu"] / max(ours["decomposition_cpu"], 1e-9)
        naive_rows.append([s["scene"], str(first(s)["objects"]), fmt(ours_geo), fmt(nv["meshing"]),
                           fmt(nv["decomposition"]), fmt(nv["mjcf"]), bound + fmt(naive_geo),
                           bound + fmt(naive_geo / ours_geo, 1), fmt(ours["decomposition_cpu"]),
                           bound + fmt(nv["decomposition_cpu"]), bound + fmt(cpu_ratio, 1),
                           fmt(ours["total"]), bound + fmt(naive_total),
                           bound + fmt(naive_total / ours["total"], 1),
                           str(s["naive"]["timed_out"])])
        quality_rows.append([s["scene"], "naive"] + summarise_quality(s["naive"]["quality"]))
    tables.append({"title": "Naive pipeline (Poisson + default CoACD) against ours (first mode), "
                            "seconds", "headers": [
                                "scene", "objects", "ours geometry+mjcf", "naive meshing",
                                "naive CoACD", "naive mjcf", "naive geometry+mjcf", "ratio",
                                "ours CoACD CPU s", "naive CoACD CPU s", "CPU ratio",
                                "ours total", "naive total", "ratio total", "timed out"],
                   "rows": naive_rows, "notes": [
                       "naive total = our load + perception (the same perception result) + its "
                       "geometry and MJCF; ours also validates and renders. '>=' marks a lower "
                       "bound (an object hit --naive-timeout; its CPU seconds are left out of "
                       "the CPU columns, so those are lower bounds too). CPU seconds count every "
                       "process and thread, so they hold up under load better than wall time."]})
    tables.append({"title": "Quality of the collision geometry", "headers": [
        "scene", "pipeline", "objects", "parts", "IoU gt mean", "IoU gt min", "vol/gt",
        "vol/mesh", "IoU mesh", "in target"], "rows": quality_rows, "notes": [
        "IoU gt: volume IoU of the union of parts with the gt mesh; vol/gt: part volume / gt "
        "volume; vol/mesh (hull excess) and IoU mesh: against the pipeline's own mesh (only "
        "watertight ones; a cropped Poisson surface usually is not); in target: |vol/mesh - 1| "
        "<= 0.1 and IoU mesh >= 0.9."]})
    for mode, c in results["curve"].items():
        rows = [[str(p["requested"]), str(p["gt_objects"]), str(p["objects"]), str(p["runs"]),
                 fmt(p["stages"]["perception"]), fmt(p["stages"]["meshing"]),
                 fmt(p["stages"]["decomposition"]), fmt(p["stages"]["total"]),
                 fmt(p["stages"]["total"] / max(p["objects"], 1)), str(p["hull_fallbacks"])]
                for p in c["points"]]
        f = c["fit"] or {}
        fit_note = (f"fit t = {f['intercept_s']:.2f} + {f['slope_s_per_object']:.2f} n s; "
                    f"log-log exponent {f['exponent']:.2f}; t(max)/t(min) = "
                    f"{f['time_ratio']:.1f} for {f['object_ratio']:.0f}x the objects ("
                    + ("linear or better" if f["time_ratio"] <= f["object_ratio"]
                       else "WORSE than linear") + ")." if f else
                    "no fit: fewer than two different object counts were built.")
        tables.append({"title": f"Objects curve, {mode} mode, seconds (median of the runs)",
                       "headers": ["k asked", "gt objects", "built", "runs", "perception", "meshing",
                                   "decomposition", "total", "per object", "hull fallbacks"],
                       "rows": rows, "notes": [fit_note]})
    tables.append(make_target_table(results))
    return tables


def make_target_table(results: dict) -> dict:
    """The issue's targets (2 cores, 640x480, 5 objects) against what was measured."""
    five = [(s["scene"], s["modes"]) for s in results["scenes"]
            if any(m["objects"] == 5 for m in s["modes"].values())]
    rows = []
    for mode, limit in (("default", 10.0), ("fast", 3.0)):
        totals = [(n, m[mode]["stages"]["total"]) for n, m in five if mode in m]
        rows.append([f"{mode} build, 5 objects < {limit:.0f} s",
                     ", ".join(f"{n} {t:.1f} s" for n, t in totals) or "-",
                     ("yes" if all(t < limit for _, t in totals) else "no") if totals else "-"])
    quality = [r for s in results["scenes"] for r in s["modes"].get("default", {}).get("quality", [])
               if r["volume_mesh"] is not None]
    ok = [r for r in quality if abs(r["volume_mesh"] - 1) <= 0.1 and r["iou_mesh"] >= 0.9]
    rows.append(["decomposition: vol within 10 %, IoU >= 0.9 (default)",
                 f"{len(ok)}/{len(quality)} objects", "yes" if quality and len(ok) == len(quality)
                 else "no"])
    forwards = [m["forward"] for m in results["model"].values()]
    rows.append(["model forward < 1 s", f"max {max(forwards):.2f} s" if forwards else
                 "not measured (no checkpoint)",
                 ("yes" if max(forwards) < 1 else "no") if forwards else "-"])
    for mode, c in results["curve"].items():
        f = c["fit"]
        if f is None:
            rows.append([f"linear growth ({mode})", "no fit (one object count)", "-"])
            continue
        rows.append([f"linear growth ({mode})", f"t ratio {f['time_ratio']:.1f} for "
                     f"{f['object_ratio']:.0f}x objects, exponent {f['exponent']:.2f}",
                     "yes" if f["time_ratio"] <= f["object_ratio"] else "no"])
    return {"title": "Targets", "headers": ["target", "measured", "met"], "rows": rows}


def print_tables(tables: list[dict]) -> None:
    from rich.console import Console
    from rich.table import Table
    console = Console()
    for t in tables:
        table = Table(title=t["title"], title_justify="left")
        for h in t["headers"]:
            table.add_column(h, overflow="fold")
        for row in t["rows"]:
            table.add_row(*row)
        console.print(table)
        for note in t.get("notes", []):
            console.print(f"  {note}", style="dim")


def render_markdown(results: dict, tables: list[dict]) -> str:
    """docs/benchmarks.md: command, machine, load, every table; no timestamps."""
    m = results["machine"]
    load0, load1 = results["load_start"], results["load_end"]
    lines = ["# Benchmarks (generated by benchmarks/run.py; see benchmarks/README.md)", "",
             "Reproduce with:", "", f"    {results['command']}", "",
             f"- Machine: {m['nproc']} CPU cores, {m['cpu']}; Python {m['python']}; "
             + ", ".join(f"{k} {v}" for k, v in m["versions"].items()),
             f"- OMP_NUM_THREADS: {m['omp_num_threads']}; MUJOCO_GL: "
             f"{os.environ.get('MUJOCO_GL')}",
             f"- Code: git {m['git']}" + (f" plus uncommitted changes in {', '.join(m['dirty'])}"
                                          if m["dirty"] else ""),
             f"- Load average (1, 5, 15 min) at start {', '.join(f'{v:.2f}' for v in load0)}; "
             f"at end {', '.join(f'{v:.2f}' for v in load1)}"]
    if max(load0[0], load1[0]) > LOAD_WARNING:
        lines.append(f"- **The 1-minute load was above {LOAD_WARNING} on {m['nproc']} cores: "
                     "other jobs shared the CPUs, so every time below is pessimistic.**")
    for t in tables:
        lines += ["", f"## {t['title']}", ""]
        if t["rows"]:
            lines.append("| " + " | ".join(t["headers"]) + " |")
            lines.append("|" + "---|" * len(t["headers"]))
            lines += ["| " + " | ".join(r) + " |" for r in t["rows"]]
        lines += [""] * bool(t["rows"]) + [f"{n}" for n in t.get("notes", [])]
    return "\n".join(lines).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    results = run_benchmarks(args, argv, log=log)
    tables = make_tables(results)
    print_tables(tables)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    kept = args.out.read_text().partition(NOTES_MARKER)[2] if args.out.is_file() else ""
    args.out.write_text(render_markdown(results, tables) + "\n" + NOTES_MARKER + kept)
    log(f"wrote {args.out} and {args.work_dir / 'results.json'}")
    return 0


if __name__ == "__main__":  # spawned workers (CoACD pool, naive worker) re-import this file
    sys.exit(main())
