"""Evaluate backends on a synthetic data set: build every scene from one view, score it.

Each build runs in its own table frame (the gt extrinsics are NOT handed to the build, the
product never has them); its results are mapped into the gt table frame with
gt_from_pred = gt_from_cam @ inv(pred.table.table_from_cam), where gt_from_cam is the view's
world_from_cam (the synth world is the gt table frame: table top z = 0).
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Callable

import numpy as np

from real2sim.config import BuildConfig, InputConfig, config_to_dict
from real2sim.errors import ConfigError, OutputError, Real2SimError
from real2sim.eval.groups import summarise_groups
from real2sim.eval.report import summarise_scenes
from real2sim.io.frame import clip_depth_range
from real2sim.io.json_format import format_json, json_ready
from real2sim.eval.score import (BoxFitter, EvalConfig, PredObject, PredScene, make_gt_objects,
                                 score_failed_build, score_scene)
from real2sim.transforms import transform_points
from real2sim.types import OrientedBox, RGBDFrame

EVAL_FORMAT = "real2sim-eval"
EVAL_VERSION = 1

# build_fn(frame, cfg) -> an object with the fields of real2sim.pipeline.BuildResult used here:
# .perception (table.table_from_cam, labels), .objects (name, table_from_body, geometry with
# .visual and .collision_parts in the body frame, flags), .stability, .timings_s.
BuildFn = Callable[[RGBDFrame, BuildConfig], object]
Progress = Callable[[int, int], None]  # (builds done, builds in total)


def _default_build_fn(frame: RGBDFrame, cfg: BuildConfig):
    from real2sim.pipeline import build_scene_from_frame
    return build_scene_from_frame(frame, cfg, out_dir=None)


def _default_box_fitter() -> BoxFitter:
    from real2sim.perception.boxes import fit_min_volume_box
    return fit_min_volume_box


def transform_box(box: OrientedBox, b_from_a: np.ndarray) -> OrientedBox:
    """The same box expressed in frame b; b_from_a (4, 4) rigid."""
    return OrientedBox(transform_points(b_from_a, np.asarray(box.center, float)),
                       b_from_a[:3, :3] @ np.asarray(box.rotation, float),
                       np.asarray(box.extents, float))


def map_build_to_gt(build, gt_from_cam: np.ndarray, total_s: float) -> PredScene:
    """PredScene of a build result in the gt table frame.

    Each object's pose box is its final body pose (after overlap resolution or settling, which
    is what the written scene holds) with the perception box's extents.
    """
    perception = build.perception
    gt_from_pred = np.asarray(gt_from_cam, float) @ np.linalg.inv(
        np.asarray(perception.table.table_from_cam, float))
    objects = []
    for k, obj in enumerate(build.objects):
        table_from_body = np.asarray(obj.table_from_body, float)
        extents = np.asarray(perception.objects[k].box.extents, float)
        box_pred = OrientedBox(table_from_body[:3, 3].copy(), table_from_body[:3, :3].copy(),
                               extents)
        gt_from_body = gt_from_pred @ table_from_body
        visual = obj.geometry.visual.copy().apply_transform(gt_from_body)
        parts = [p.copy().apply_transform(gt_from_body) for p in obj.geometry.collision_parts]
        objects.append(PredObject(obj.name, transform_box(box_pred, gt_from_pred), visual, parts,
                                  list(getattr(obj, "flags", []))))
    return PredScene(objects, np.asarray(perception.labels), build.stability,
                     dict(build.timings_s), total_s)


def frame_from_view(view, input_cfg: InputConfig | None = None) -> RGBDFrame:
    """The build's input: a SynthView's images and intrinsics, without its extrinsics, and
    its depth clipped to input_cfg's range (default InputConfig()) as `load_frame` clips a
    depth file, so the scores are those of `real2sim build` on the view's files."""
    cfg = InputConfig() if input_cfg is None else input_cfg
    return RGBDFrame(color=view.color, depth_m=clip_depth_range(view.depth_m.copy(), cfg),
                     intrinsics=view.intrinsics, scene_from_cam=None)


def _pick_view(scene, view: int | str):
    if view == "first":
        index = 0
    elif isinstance(view, int) and not isinstance(view, bool):
        index = view
    else:
        raise ConfigError(f"view={view!r}: pass a view index (0, 1, ...) or 'first'")
    if not scene.views:
        raise ConfigError(f"{scene.path}: scene has no view folders; regenerate the data set")
    if not 0 <= index < len(scene.views):
        raise ConfigError(f"{scene.path}: view {index} requested but the scene has "
                          f"{len(scene.views)} views; choose 0..{len(scene.views) - 1}")
    return scene.views[index]


def _backend_cfg(cfg: BuildConfig, backend: str) -> BuildConfig:
    # The preview image goes to a deleted temp folder: skip rendering it.
    return dataclasses.replace(cfg, backend=backend,
                               render=dataclasses.replace(cfg.render, preview=False))


def evaluate_dataset(data_dir: str | Path, backends: list[str], view: int | str = "first",
                     out_json: str | Path | None = None, cfg: BuildConfig | None = None,
                     limit: int | None = None, progress: Progress | None = None,
                     build_fn: BuildFn | None = None, fit_box: BoxFitter | None = None,
                     eval_cfg: EvalConfig | None = None,
                     layouts: list[str] | None = None) -> dict:
    """Build each scene of a data set from one view with each backend and score it.

    Returns (and writes to `out_json` when given) {"format", "version", "data_dir", "view",
    "config", "eval_config", "backends": {name: {"summary": {...}, "groups": {...},
    "scenes": [...]}}}; see score.score_scene for a scene record, report.summarise_scenes for
    the summary and groups.summarise_groups for the per-layout and per-split summaries.
    layouts: evaluate only the scenes of these layouts (all when None); limit: at most this
    many scenes (after the layout filter).
    A build that raises a Real2SimError counts as a failed scene (all its objects missed).
    build_fn / fit_box: injectable for tests; default the pipeline and perception's fitter.
    progress(done, total) is called after each build (total = scenes x backends).
    """
    from real2sim.synth.dataset import load_dataset

    if not backends:
        raise ConfigError("evaluate_dataset: no backend given; pass e.g. ['geometric']")
    if limit is not None and limit < 1:
        raise ConfigError(f"limit={limit}: must be >= 1 (or None for all scenes)")
    cfg = BuildConfig() if cfg is None else cfg
    eval_cfg = EvalConfig() if eval_cfg is None else eval_cfg
    build_fn = _default_build_fn if build_fn is None else build_fn
    fit_box = _default_box_fitter() if fit_box is None else fit_box
    scenes = _select_scenes(load_dataset(data_dir), layouts, limit)
    n_scenes = len(scenes)
    records: dict[str, list[dict]] = {b: [] for b in backends}
    for i, scene in scenes:
        chosen = _pick_view(scene, view)
        gt = make_gt_objects(scene, fit_box)
        masks = chosen.masks
        for backend in backends:
            seed = cfg.seed + 1000 * i  # the same samples for every backend of a scene
            start = time.perf_counter()
            try:
                build = build_fn(frame_from_view(chosen, cfg.input), _backend_cfg(cfg, backend))
                pred = map_build_to_gt(build, chosen.world_from_cam, time.perf_counter() - start)
                record = score_scene(pred, gt, masks, eval_cfg, seed)
            except Real2SimError as exc:
                record = score_failed_build(gt, f"{type(exc).__name__}: {exc}",
                                            time.perf_counter() - start)
            record["scene"] = scene.scene_id
            record["layout"], record["split"] = scene.layout, scene.split
            records[backend].append(record)
            if progress:
                progress(sum(len(r) for r in records.values()), n_scenes * len(backends))
    result = {
        "format": EVAL_FORMAT, "version": EVAL_VERSION, "data_dir": Path(data_dir).name,
        "view": view, "n_scenes": n_scenes, "config": config_to_dict(cfg),
        "eval_config": dataclasses.asdict(eval_cfg),
        "backends": {b: {"summary": summarise_scenes(records[b], eval_cfg.miou_thresholds),
                         "groups": summarise_groups(records[b], eval_cfg.miou_thresholds),
                         "scenes": records[b]} for b in backends},
    }
    result = json_ready(result)
    if out_json is not None:
        write_eval_json(result, out_json)
    return result


def _select_scenes(dataset, layouts: list[str] | None, limit: int | None) -> list[tuple]:
    """(index, SynthScene) of the scenes to evaluate, in data set order."""
    from real2sim.synth.config import LAYOUTS

    unknown = sorted(set(layouts or ()) - set(LAYOUTS))
    if unknown:
        raise ConfigError(f"--layout {', '.join(unknown)}: unknown; valid: {', '.join(LAYOUTS)}")
    chosen = []
    for i in range(len(dataset)):
        if limit is not None and len(chosen) >= limit:
            break
        scene = dataset.load_scene(i)
        if not layouts or scene.layout in layouts:
            chosen.append((i, scene))
    if not chosen:
        raise ConfigError(f"{dataset.path}: no scene of layout {', '.join(layouts or ())}; "
                          "the data set has other layouts (see its scene.json files)")
    return chosen


def write_eval_json(result: dict, path: str | Path) -> None:
    """Write an evaluation result as sorted, indented JSON (nan and inf become null)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(format_json(result))
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the evaluation JSON ({exc.strerror}); "
                          "choose a writable path") from None
