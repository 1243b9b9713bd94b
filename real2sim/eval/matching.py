"""Object matching between two views of the same scene by latent similarity (paper Table II).

Protocol, per scene with at least two views:
1. Run only the backend's perception on each view (its own table frame; no gt extrinsics).
2. Assign predicted objects to gt objects of that view by mask IoU (predicted labels image vs
   masks.png), one-to-one (Hungarian), pairs below `min_mask_iou` dropped.
3. Keep the gt objects assigned in both views. Each view-a object is matched to the view-b
   object of highest similarity; it is correct when that is the same gt object.

Descriptors compared: the object latent z_k (ObjectEstimate.latent, the posterior mean) by
cosine similarity (the paper's main row) and by L2 distance (its ablation), z_k standardised
over the data set then cosine, and a non-learned baseline (mean observed colour + sorted box
extents, standardised over the data set, cosine) in the role of the paper's pretrained-feature
comparison. Each is also scored with a one-to-one (Hungarian) assignment. Chance is the expected accuracy of a uniform guess: the mean over counted objects
of 1 / (candidates in view b).
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from real2sim.config import BuildConfig, config_to_dict
from real2sim.errors import ConfigError, Real2SimError
from real2sim.eval.metrics import match_objects
from real2sim.io.json_format import json_ready
from real2sim.types import ObjectEstimate, PerceptionResult, RGBDFrame

MATCHING_FORMAT = "real2sim-matching"
MATCHING_VERSION = 1

PerceiveFn = Callable[[RGBDFrame, BuildConfig], PerceptionResult]
Progress = Callable[[int, int], None]  # (scenes done, scenes in total)

# method key -> (descriptor, similarity, assignment, table title). "best" takes each object's
# most similar candidate (the paper's protocol); "one_to_one" the Hungarian assignment that
# maximises total similarity, as a rearrangement planner that knows the objects are the same
# set would.
METHODS: dict[str, tuple[str, str, str, str]] = {
    "latent_cosine": ("latent", "cosine", "best", "z_k, cosine (paper)"),
    "latent_l2": ("latent", "l2", "best", "z_k, L2 distance (paper ablation)"),
    "latent_std_cosine": ("latent_std", "cosine", "best", "z_k standardised, cosine"),
    "latent_cosine_one_to_one": ("latent", "cosine", "one_to_one", "z_k, cosine, one-to-one"),
    "baseline_cosine": ("baseline_std", "cosine", "best",
                        "colour + extents, cosine (no learning)"),
    "baseline_cosine_one_to_one": ("baseline_std", "cosine", "one_to_one",
                                   "colour + extents, cosine, one-to-one"),
}


@dataclass(frozen=True)
class MatchingConfig:
    """The matching protocol's one knob (lives here: only this evaluation uses it)."""

    min_mask_iou: float = 0.3  # a prediction stands for a gt object from this mask IoU on
    min_common_objects: int = 2  # scenes with fewer objects seen in both views are not counted
    # (with one candidate a match is always right and would inflate the accuracy)


def resample_nearest(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) label image resampled to `shape` by nearest pixel centre (labels stay labels)."""
    rows = ((np.arange(shape[0]) + 0.5) * image.shape[0] / shape[0]).astype(int)
    cols = ((np.arange(shape[1]) + 0.5) * image.shape[1] / shape[1]).astype(int)
    return image[np.ix_(rows, cols)]


def assign_predictions_to_gt(labels: np.ndarray, masks: np.ndarray, n_pred: int, n_gt: int,
                             min_iou: float = 0.3) -> tuple[dict[int, int], np.ndarray]:
    """One-to-one assignment of predicted objects to gt objects by mask IoU.

    labels: (H, W) int, 0 background, k+1 prediction k, -1 invalid depth (excluded).
    masks: (H', W') int, 0 background, g+1 gt object g; resampled to labels' size if needed.
    Returns ({gt index: pred index}, iou (n_pred, n_gt) float).
    """
    labels = np.asarray(labels)
    masks = np.asarray(masks)
    if masks.shape != labels.shape:
        masks = resample_nearest(masks, labels.shape)
    valid = labels >= 0
    pred_ids = np.where(valid, labels, 0).ravel()
    gt_ids = np.where(valid, masks, 0).ravel()
    inside = (pred_ids <= n_pred) & (gt_ids <= n_gt)
    # joint histogram of (pred label, gt label) over valid pixels: (n_pred+1, n_gt+1)
    joint = np.zeros((n_pred + 1, n_gt + 1), np.int64)
    np.add.at(joint, (pred_ids[inside], gt_ids[inside]), 1)
    area_pred = np.bincount(pred_ids, minlength=n_pred + 1)[1:n_pred + 1]
    area_gt = np.bincount(gt_ids, minlength=n_gt + 1)[1:n_gt + 1]
    inter = joint[1:, 1:].astype(float)
    union = area_pred[:, None] + area_gt[None, :] - inter
    iou = np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)
    cost = np.where(iou > 0, 1.0 - iou, np.inf)
    match = match_objects(cost, max_cost=1.0 - min_iou)
    return match.pred_for_gt(), iou


def describe_baseline(obj: ObjectEstimate) -> np.ndarray:
    """(6,) non-learned descriptor: mean observed RGB in [0, 1], then box extents in metres
    sorted longest first (sorting makes it independent of the box's axis order)."""
    extents = np.sort(np.asarray(obj.box.extents, float))[::-1]
    return np.concatenate([np.asarray(obj.mean_color, float), extents])


def similarity_matrix(desc_a: np.ndarray, desc_b: np.ndarray, metric: str = "cosine"
                      ) -> np.ndarray:
    """(A, B) similarity, larger is more alike: cosine of the vectors, or minus L2 distance.

    desc_a: (A, D), desc_b: (B, D) float.
    """
    desc_a, desc_b = np.asarray(desc_a, float), np.asarray(desc_b, float)
    if metric == "cosine":
        norm_a = np.linalg.norm(desc_a, axis=1, keepdims=True)
        norm_b = np.linalg.norm(desc_b, axis=1, keepdims=True)
        # a zero vector has no direction: it is equally (un)like everything
        unit_a = np.divide(desc_a, norm_a, out=np.zeros_like(desc_a), where=norm_a > 0)
        unit_b = np.divide(desc_b, norm_b, out=np.zeros_like(desc_b), where=norm_b > 0)
        return unit_a @ unit_b.T
    if metric == "l2":
        return -np.linalg.norm(desc_a[:, None, :] - desc_b[None, :, :], axis=2)
    raise ConfigError(f"similarity metric '{metric}' is unknown; choose cosine or l2")


def match_by_similarity(similarity: np.ndarray, assignment: str = "best") -> np.ndarray:
    """(A,) view-b index chosen for each view-a row of the (A, B) similarity.

    "best": the most similar candidate (several rows may pick the same one; ties go to the
    lowest index). "one_to_one": the Hungarian assignment of maximum total similarity (needs
    A <= B).
    """
    similarity = np.asarray(similarity, float)
    if assignment == "best":
        return np.argmax(similarity, axis=1)
    if assignment == "one_to_one":
        if similarity.shape[0] > similarity.shape[1]:
            raise ConfigError(f"one-to-one matching of {similarity.shape[0]} objects to "
                              f"{similarity.shape[1]} candidates is impossible; use 'best'")
        rows, cols = linear_sum_assignment(-similarity)
        chosen = np.empty(similarity.shape[0], int)
        chosen[rows] = cols
        return chosen
    raise ConfigError(f"assignment '{assignment}' is unknown; choose best or one_to_one")


def standardise(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-dimension mean (D,) and std (D,) of (N, D) vectors; a constant dimension gets std 1
    so it contributes nothing instead of dividing by zero."""
    vectors = np.asarray(vectors, float)
    mean = vectors.mean(axis=0)
    std = vectors.std(axis=0)
    return mean, np.where(std > 1e-12, std, 1.0)


def _perceive_scene(scene, views: tuple[int, int], perceive_fn: PerceiveFn, cfg: BuildConfig,
                    backend: str, match_cfg: MatchingConfig) -> dict:
    """Perception of both views and the gt assignment: a scene record with raw descriptors
    (removed again before the JSON is written)."""
    from real2sim.eval.runner import frame_from_view

    record: dict = {"scene": scene.scene_id, "n_gt": len(scene.objects), "skipped": None,
                    "error": None, "n_views_run": 0, "seconds": 0.0}
    if len(scene.views) <= max(views):
        record["skipped"] = "too_few_views"
        record["error"] = f"the scene has {len(scene.views)} views, needs view {max(views)}"
        return record
    per_view = []
    for v in views:
        view = scene.views[v]
        start = time.perf_counter()
        try:
            # the view's images are read here (lazily), so a broken file lands in the record
            perception = perceive_fn(frame_from_view(view, cfg.input), cfg)
        except Real2SimError as exc:
            record["error"] = f"view {v}: {type(exc).__name__}: {exc}"
            record["skipped"] = "perception_failed"
            return record
        finally:
            record["seconds"] += time.perf_counter() - start
            record["n_views_run"] += 1
        gt_to_pred, _ = assign_predictions_to_gt(perception.labels, view.masks,
                                                 len(perception.objects), len(scene.objects),
                                                 match_cfg.min_mask_iou)
        for g, p in sorted(gt_to_pred.items()):
            if perception.objects[p].latent is None:
                raise ConfigError(
                    f"backend '{backend}' gave no object latent z_k ({scene.scene_id} view {v}); "
                    "object matching needs a learned backend: use --backend dreamup3d")
        per_view.append({"n_pred": len(perception.objects), "gt_to_pred": gt_to_pred,
                         "objects": perception.objects})
    common = sorted(set(per_view[0]["gt_to_pred"]) & set(per_view[1]["gt_to_pred"]))
    record.update(
        n_pred=[pv["n_pred"] for pv in per_view],
        n_assigned=[len(pv["gt_to_pred"]) for pv in per_view],
        common=[scene.objects[g].name for g in common])
    if len(common) < match_cfg.min_common_objects:
        record["skipped"] = "too_few_common_objects"
        return record
    for name, pv in zip(("a", "b"), per_view):
        objs = [pv["objects"][pv["gt_to_pred"][g]] for g in common]
        record[f"_latent_{name}"] = np.stack([np.asarray(o.latent, float).ravel() for o in objs])
        record[f"_baseline_{name}"] = np.stack([describe_baseline(o) for o in objs])
    if record["_latent_a"].shape[1] != record["_latent_b"].shape[1]:
        raise ConfigError(f"{scene.scene_id}: latents of views {views} differ in size; both "
                          "views must be perceived with the same checkpoint")
    return record


def _score_records(records: list[dict]) -> None:
    """Standardise over all counted objects, then match and score every counted scene."""
    counted = [r for r in records if r["skipped"] is None]
    if not counted:
        return
    stats = {}
    for kind in ("latent", "baseline"):
        stacked = np.concatenate([r[f"_{kind}_{s}"] for r in counted for s in ("a", "b")])
        stats[kind] = standardise(stacked)
    for r in counted:
        descriptors = {"latent": (r["_latent_a"], r["_latent_b"])}
        for kind, key in (("latent", "latent_std"), ("baseline", "baseline_std")):
            mean, std = stats[kind]
            descriptors[key] = ((r[f"_{kind}_a"] - mean) / std, (r[f"_{kind}_b"] - mean) / std)
        names = r["common"]
        r["matches"] = {}
        for method, (desc, metric, assignment, _) in METHODS.items():
            sim = similarity_matrix(*descriptors[desc], metric=metric)
            best = match_by_similarity(sim, assignment)
            r["matches"][method] = {"pred": [names[j] for j in best],
                                    "correct": int(np.sum(best == np.arange(len(names)))),
                                    "similarity": sim}


def summarise_matching(records: list[dict]) -> dict:
    """Accuracy per method pooled over all counted objects, chance, counts and timings."""
    counted = [r for r in records if r["skipped"] is None and "matches" in r]
    n_objects = sum(len(r["common"]) for r in counted)
    skipped: dict[str, int] = {}
    for r in records:
        if r["skipped"] is not None:
            skipped[r["skipped"]] = skipped.get(r["skipped"], 0) + 1
    methods = {}
    for method in METHODS:
        correct = sum(r["matches"][method]["correct"] for r in counted)
        methods[method] = {"accuracy": correct / n_objects if n_objects else None,
                           "n_correct": correct}
    # mean over objects of 1 / candidates: each counted scene contributes len(common) objects
    # of chance 1 / len(common), i.e. exactly 1 in the sum
    chance = len(counted) / n_objects if n_objects else None
    perceived = [r for r in records if "n_assigned" in r]
    n_gt_seen = 2 * sum(r["n_gt"] for r in perceived)
    n_assigned = sum(sum(r["n_assigned"]) for r in perceived)
    views_run = sum(r["n_views_run"] for r in records)
    seconds = sum(r["seconds"] for r in records)
    return {
        "methods": methods, "chance": chance, "n_objects": n_objects,
        "n_scenes_counted": len(counted), "n_scenes": len(records), "skipped": skipped,
        "gt_assignment_rate": n_assigned / n_gt_seen if n_gt_seen else None,
        "seconds_total": seconds, "seconds_per_view": seconds / views_run if views_run else None,
    }


def evaluate_object_matching(data_dir: str | Path, cfg: BuildConfig | None = None,
                             backend: str = "dreamup3d", views: Sequence[int] = (0, 1),
                             limit: int | None = None, progress: Progress | None = None,
                             perceive_fn: PerceiveFn | None = None,
                             match_cfg: MatchingConfig | None = None) -> dict:
    """Object matching accuracy between two views of every scene of a synthetic data set.

    Returns a JSON-ready dict {"format", "version", "data_dir", "backend", "views", "config",
    "matching_config", "summary": summarise_matching(...), "scenes": [per-scene records]}.
    A view whose perception raises a Real2SimError skips its scene (recorded with the error).
    perceive_fn(frame, cfg) -> PerceptionResult: injectable for tests; default the backend's
    perception from real2sim.pipeline.resolve_backend(backend).
    progress(done, total) is called after each scene.
    """
    from real2sim.synth.dataset import load_dataset

    views = tuple(int(v) for v in views)
    if len(views) != 2 or views[0] == views[1] or min(views) < 0:
        raise ConfigError(f"views={views}: pass two different view indices, e.g. (0, 1)")
    if limit is not None and limit < 1:
        raise ConfigError(f"limit={limit}: must be >= 1 (or None for all scenes)")
    cfg = BuildConfig() if cfg is None else cfg
    cfg = dataclasses.replace(cfg, backend=backend)
    match_cfg = MatchingConfig() if match_cfg is None else match_cfg
    if perceive_fn is None:
        from real2sim.pipeline import resolve_backend
        perceive_fn = resolve_backend(backend)
    dataset = load_dataset(data_dir)
    n_scenes = len(dataset) if limit is None else min(limit, len(dataset))
    records = []
    for i in range(n_scenes):
        records.append(_perceive_scene(dataset.load_scene(i), views, perceive_fn, cfg, backend,
                                       match_cfg))
        if progress:
            progress(i + 1, n_scenes)
    _score_records(records)
    for r in records:
        for key in [k for k in r if k.startswith("_")]:
            del r[key]  # raw descriptors: large and not part of the result
    return json_ready({
        "format": MATCHING_FORMAT, "version": MATCHING_VERSION, "data_dir": Path(data_dir).name,
        "backend": backend, "views": list(views), "config": config_to_dict(cfg),
        "matching_config": dataclasses.asdict(match_cfg),
        "summary": summarise_matching(records), "scenes": records,
    })
