"""Score one built scene against its ground truth (both already in the gt table frame).

Per scene this gives: reconstruction distances of the union of visual meshes (DHD, chamfer),
Hungarian matching of predicted to gt objects, per matched object the pose box IoU (symmetric
rule for symmetric gt objects), the centre and yaw errors and the volumetric IoU of the
collision geometry, segmentation of the input view (mask IoU, ARI), physics and timings.
Unmatched gt objects score 0 IoU.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import trimesh

from real2sim.eval.boxes3d import box_iou_3d, symmetric_box_iou, upright_yaw_error_deg
from real2sim.eval.metrics import (MetricError, adjusted_rand_index, directed_hausdorff_mean,
                                   mask_iou, match_objects, sample_surface_points,
                                   volumetric_iou)
from real2sim.types import OrientedBox, StabilityReport

BoxFitter = Callable[..., OrientedBox]  # fit_min_volume_box(points_table, upright=True)


@dataclass(frozen=True)
class EvalConfig:
    """Sampling sizes and matching gate of the evaluation (lives here: only eval uses it)."""

    surface_samples: int = 4000  # gt/pred surface points per scene for DHD and chamfer
    volume_samples: int = 20000  # uniform samples per object pair for volumetric IoU (~0.5 %)
    match_center_fraction: float = 0.5  # pred centre within this x largest gt extent to match
    miou_thresholds: tuple[float, ...] = (0.3, 0.5, 0.7)  # the paper's Table III thresholds


@dataclass
class GtObject:
    """One ground-truth object in the gt table frame: mesh (watertight trimesh), its min-volume
    box (same fitter as perception), symmetry ("none" | "axial_z" | "spherical")."""

    name: str
    mesh_gt: trimesh.Trimesh
    box: OrientedBox
    symmetry: str


@dataclass
class PredObject:
    """One predicted object mapped into the gt table frame: its pose box (body frame = box
    frame), visual mesh and convex collision parts (trimesh) in the gt table frame."""

    name: str
    box: OrientedBox
    visual_gt: trimesh.Trimesh
    collision_gt: list
    flags: list[str] = field(default_factory=list)


@dataclass
class PredScene:
    """A build mapped into the gt table frame. labels: (H, W) int32 as PerceptionResult.labels."""

    objects: list[PredObject]
    labels: np.ndarray
    stability: StabilityReport | None
    timings_s: dict[str, float]
    total_s: float


def make_gt_objects(synth_scene, fit_box: BoxFitter) -> list[GtObject]:
    """GtObjects of a loaded SynthScene; boxes from the mesh vertices in the gt table frame."""
    out = []
    for obj in synth_scene.objects:
        mesh_gt = obj.mesh_world()  # the synth world is the gt table frame
        box = fit_box(np.asarray(mesh_gt.vertices, float), upright=True)
        out.append(GtObject(obj.name, mesh_gt, box, obj.symmetry))
    return out


def match_cost(pred: list[PredObject], gt: list[GtObject], center_fraction: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """Centre-distance cost (P, G) in metres, and its gate (G,): a pair is allowed when the
    predicted box centre lies within center_fraction x the gt box's largest extent.

    Centre distance rather than box IoU: a detection with a wrong orientation is still the
    right object, and the pose metric should score it, not the detector drop it.
    """
    pred_c = np.array([p.box.center for p in pred], float).reshape(-1, 3)
    gt_c = np.array([g.box.center for g in gt], float).reshape(-1, 3)
    cost = np.linalg.norm(pred_c[:, None, :] - gt_c[None, :, :], axis=2)  # (P, G)
    gate = np.array([center_fraction * float(np.max(g.box.extents)) for g in gt])
    return np.where(cost <= gate[None, :], cost, np.inf), gate


def _pose_iou(pred: PredObject, gt: GtObject) -> float:
    if gt.symmetry == "none":
        return box_iou_3d(pred.box, gt.box)
    return symmetric_box_iou(pred.box, gt.box, pred_points=np.asarray(pred.visual_gt.vertices),
                             gt_points=np.asarray(gt.mesh_gt.vertices))


def _resample_nearest(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) image resampled to `shape` by nearest pixel centre (labels stay labels)."""
    rows = ((np.arange(shape[0]) + 0.5) * image.shape[0] / shape[0]).astype(int)
    cols = ((np.arange(shape[1]) + 0.5) * image.shape[1] / shape[1]).astype(int)
    return image[np.ix_(rows, cols)]


def score_segmentation(labels: np.ndarray, masks: np.ndarray, pred_for_gt: dict[int, int],
                       n_gt: int) -> dict:
    """Mask IoU per gt object (0 when unmatched) and ARI on the input view.

    labels: (H, W) predicted, 0 background, k+1 prediction k, -1 invalid depth (excluded).
    masks: (H', W') gt, 0 background, k+1 gt object k; resampled to labels' size if needed.
    ari: over all valid pixels; fg_ari: over gt foreground pixels only (the usual OCGM score).
    """
    labels = np.asarray(labels)
    if masks.shape != labels.shape:
        masks = _resample_nearest(masks, labels.shape)
    valid = labels >= 0
    ious = []
    for g in range(n_gt):
        p = pred_for_gt.get(g)
        gt_mask = (masks == g + 1) & valid
        ious.append(0.0 if p is None else mask_iou(labels == p + 1, gt_mask))
    fg = valid & (masks > 0)
    return {
        "mask_iou": ious,
        "ari": adjusted_rand_index(masks[valid], labels[valid]) if valid.any() else None,
        "fg_ari": adjusted_rand_index(masks[fg], labels[fg]) if fg.any() else None,
    }


def score_physics(stability: StabilityReport | None) -> dict:
    """Validation verdict and the worst drift of any object over the settle check."""
    if stability is None:
        return {"passed": None, "max_translation_m": None, "max_rotation_deg": None,
                "max_penetration_m": None, "has_nan": None}
    return {
        "passed": bool(stability.passed),
        "max_translation_m": max(stability.translation_m.values(), default=0.0),
        "max_rotation_deg": max(stability.rotation_deg.values(), default=0.0),
        "max_penetration_m": float(stability.max_penetration_m),
        "has_nan": bool(stability.has_nan),
    }


def _score_reconstruction(pred: PredScene, gt: list[GtObject], gt_points: np.ndarray,
                          cfg: EvalConfig, seed: int) -> dict:
    """DHD (gt samples -> predicted surface) and a point-to-surface chamfer: DHD plus the mean
    distance of predicted surface samples to the gt surface. Exact distances to the other
    surface (not to its samples), so a perfect reconstruction scores 0 in both."""
    visuals = [p.visual_gt for p in pred.objects if len(p.visual_gt.faces)]
    if not visuals:
        return {"dhd_m": None, "chamfer_m": None}
    dhd = directed_hausdorff_mean(gt_points, visuals)
    pred_points = sample_surface_points(visuals, cfg.surface_samples, seed + 1)
    back = directed_hausdorff_mean(pred_points, [g.mesh_gt for g in gt])
    return {"dhd_m": dhd, "chamfer_m": dhd + back}


def score_scene(pred: PredScene, gt: list[GtObject], masks: np.ndarray, cfg: EvalConfig,
                seed: int) -> dict:
    """All metrics of one scene as a JSON-ready dict (None where a metric is undefined)."""
    warnings: list[str] = []
    if gt:
        gt_points = sample_surface_points([g.mesh_gt for g in gt], cfg.surface_samples, seed)
        record = _score_reconstruction(pred, gt, gt_points, cfg, seed)
    else:
        record = {"dhd_m": None, "chamfer_m": None}  # nothing to reconstruct
    cost, _ = match_cost(pred.objects, gt, cfg.match_center_fraction)
    match = match_objects(cost)
    pred_for_gt = match.pred_for_gt()
    objects = []
    for g, gt_obj in enumerate(gt):
        p = pred_for_gt.get(g)
        entry = {"gt": gt_obj.name, "symmetry": gt_obj.symmetry, "pred": None, "box_iou": 0.0,
                 "volumetric_iou": 0.0, "center_error_m": None, "yaw_error_deg": None}
        if p is not None:
            pred_obj = pred.objects[p]
            entry.update(pred=pred_obj.name, box_iou=_pose_iou(pred_obj, gt_obj),
                         center_error_m=float(np.linalg.norm(pred_obj.box.center
                                                             - gt_obj.box.center)),
                         # a symmetric object's yaw is not defined (issue 13's 5 deg target)
                         yaw_error_deg=(upright_yaw_error_deg(pred_obj.box, gt_obj.box)
                                        if gt_obj.symmetry == "none" else None))
            try:
                # MuJoCo collides with the convex hull of each collision mesh: test halfspaces.
                entry["volumetric_iou"] = volumetric_iou(
                    pred_obj.collision_gt, gt_obj.mesh_gt, cfg.volume_samples,
                    seed + 7 * g, convex_parts_a=True)
            except MetricError as exc:
                entry["volumetric_iou"] = None
                warnings.append(f"{gt_obj.name}: volumetric IoU undefined ({exc})")
        objects.append(entry)
    seg = score_segmentation(pred.labels, masks, pred_for_gt, len(gt))
    for entry, iou in zip(objects, seg["mask_iou"]):
        entry["mask_iou"] = iou
    record.update(
        objects=objects, n_pred=match.n_pred, n_gt=match.n_gt, n_matched=len(match.pairs),
        precision=match.precision if match.n_pred else None, recall=match.recall,
        ari=seg["ari"], fg_ari=seg["fg_ari"], physics=score_physics(pred.stability),
        timings_s=dict(pred.timings_s), total_s=pred.total_s, warnings=warnings, error=None)
    return record


def score_failed_build(gt: list[GtObject], error: str, total_s: float) -> dict:
    """The record of a scene whose build raised: every gt object is missed."""
    objects = [{"gt": g.name, "symmetry": g.symmetry, "pred": None, "box_iou": 0.0,
                "volumetric_iou": 0.0, "center_error_m": None, "yaw_error_deg": None,
                "mask_iou": 0.0} for g in gt]
    return {"dhd_m": None, "chamfer_m": None, "objects": objects, "n_pred": 0, "n_gt": len(gt),
            "n_matched": 0, "precision": None, "recall": 0.0 if gt else None, "ari": None,
            "fg_ari": None, "physics": score_physics(None), "timings_s": {},
            "total_s": total_s, "warnings": [], "error": error}
