"""Summaries of evaluation results, their compare rows and the Markdown tables (docs/results.md).

The compare layout has backends as rows and metrics as columns, like the paper's Tables I
(reconstruction, time) and III (pose mIoU); the terminal tables are drawn by the CLI
(real2sim_cli/render_eval.py) from compare_rows and format_cell.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Sequence

import numpy as np

from real2sim.errors import InputFileError

# (key in the summary, column title, scale, format): DHD and chamfer are shown in millimetres.
# Grouped so each table fits an 80-column terminal; the groups follow the paper's tables.
COMPARE_GROUPS: dict[str, list[tuple[str, str, float, str]]] = {
    "reconstruction and speed (cf. paper Table I)": [
        ("dhd_m", "DHD mm", 1000.0, "{:.1f}"),
        ("chamfer_m", "Chamfer mm", 1000.0, "{:.1f}"),
        ("volumetric_iou", "Vol IoU", 1.0, "{:.2f}"),
        ("seconds_per_scene", "s/scene", 1.0, "{:.2f}"),
    ],
    "pose (cf. paper Table III)": [
        ("miou@0.3", "mIoU(0.3)", 1.0, "{:.2f}"),
        ("miou@0.5", "mIoU(0.5)", 1.0, "{:.2f}"),
        ("miou@0.7", "mIoU(0.7)", 1.0, "{:.2f}"),
        ("box_iou", "mean IoU", 1.0, "{:.2f}"),
    ],
    "pose errors of matched objects (issue 13)": [
        ("center_error_median_m", "centre mm", 1000.0, "{:.1f}"),
        ("yaw_error_median_deg", "yaw deg", 1.0, "{:.1f}"),
        ("yaw_within_5deg", "yaw <= 5", 1.0, "{:.0%}"),
    ],
    "detection, segmentation, physics": [
        ("precision", "Prec", 1.0, "{:.2f}"),
        ("recall", "Rec", 1.0, "{:.2f}"),
        ("mask_iou", "Mask IoU", 1.0, "{:.2f}"),
        ("fg_ari", "FG-ARI", 1.0, "{:.2f}"),
        ("physics_pass_rate", "Stable", 1.0, "{:.0%}"),
        ("max_translation_m", "drift mm", 1000.0, "{:.1f}"),
    ],
}
COMPARE_COLUMNS = [column for group in COMPARE_GROUPS.values() for column in group]


def _mean(values) -> float | None:
    values = [float(v) for v in values if v is not None]
    return float(np.mean(values)) if values else None


def _std(values) -> float | None:
    values = [float(v) for v in values if v is not None]
    return float(np.std(values)) if values else None


def _median(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def summarise_scenes(records: list[dict], thresholds: Sequence[float] = (0.3, 0.5, 0.7)) -> dict:
    """Aggregate scene records of one backend (see score.score_scene).

    Object metrics (box IoU, mIoU shares, volumetric and mask IoU) average over all gt objects,
    missed ones as 0; precision and recall pool the counts of all scenes; DHD, chamfer and ARI
    average over the scenes where they are defined (n_reconstructed says how many); the physics
    pass rate counts a failed build as not passing; centre and yaw errors are medians over
    the matched objects that have them (score.score_scene).
    """
    objects = [o for r in records for o in r["objects"]]
    box_ious = [o["box_iou"] for o in objects]
    n_pred = sum(r["n_pred"] for r in records)
    n_gt = sum(r["n_gt"] for r in records)
    n_matched = sum(r["n_matched"] for r in records)
    physics = [r["physics"] for r in records]
    stage_keys = sorted({k for r in records for k in r["timings_s"]})
    yaws = [o["yaw_error_deg"] for o in objects if o.get("yaw_error_deg") is not None]
    summary = {
        "n_scenes": len(records),
        "n_failed": sum(r["error"] is not None for r in records),
        "n_reconstructed": sum(r["dhd_m"] is not None for r in records),
        "n_gt_objects": n_gt,
        "dhd_m": _mean(r["dhd_m"] for r in records),
        "dhd_std_m": _std(r["dhd_m"] for r in records),
        "chamfer_m": _mean(r["chamfer_m"] for r in records),
        "volumetric_iou": _mean(o["volumetric_iou"] for o in objects),
        "box_iou": _mean(box_ious),
        "precision": n_matched / n_pred if n_pred else None,
        "recall": n_matched / n_gt if n_gt else None,
        "mask_iou": _mean(o["mask_iou"] for o in objects),
        "center_error_median_m": _median(o.get("center_error_m") for o in objects),
        "yaw_error_median_deg": _median(yaws),
        "yaw_within_5deg": sum(y <= 5.0 for y in yaws) / len(yaws) if yaws else None,
        "ari": _mean(r["ari"] for r in records),
        "fg_ari": _mean(r["fg_ari"] for r in records),
        "physics_pass_rate": (sum(p["passed"] is True for p in physics) / len(records)
                              if records else None),
        "max_translation_m": _mean(p["max_translation_m"] for p in physics),
        "max_rotation_deg": _mean(p["max_rotation_deg"] for p in physics),
        "seconds_per_scene": _mean(r["total_s"] for r in records),
        "stage_seconds": {k: _mean(r["timings_s"].get(k) for r in records) for k in stage_keys},
    }
    for t in thresholds:
        summary[f"miou@{t:g}"] = float(np.mean(np.asarray(box_ious) >= t)) if box_ious else None
    return summary


def compare_rows(results: dict | Sequence[dict]) -> list[dict]:
    """One row per backend: {"backend", column key: value}. `results`: one evaluation result
    or several (e.g. read from JSON files); a backend seen twice keeps its last result."""
    results = [results] if isinstance(results, dict) else list(results)
    rows: dict[str, dict] = {}
    for result in results:
        for backend, entry in result["backends"].items():
            summary = entry["summary"]
            rows[backend] = {"backend": backend,
                             **{key: summary.get(key) for key, *_ in COMPARE_COLUMNS}}
    return list(rows.values())


def scene_rows(result: dict, backend: str) -> list[dict]:
    """One backend's scenes with their main numbers: {"scene", "dhd_m", "box_iou" and
    "volumetric_iou" (means over the scene's objects, None without any), "precision",
    "recall", "passed" (None when not built), "total_s"}."""
    rows = []
    for r in result["backends"][backend]["scenes"]:
        ious = [o["box_iou"] for o in r["objects"]]
        vols = [o["volumetric_iou"] for o in r["objects"] if o["volumetric_iou"] is not None]
        rows.append({"scene": r["scene"], "dhd_m": r["dhd_m"],
                     "box_iou": float(np.mean(ious)) if ious else None,
                     "volumetric_iou": float(np.mean(vols)) if vols else None,
                     "precision": r["precision"], "recall": r["recall"],
                     "passed": r["physics"]["passed"], "total_s": r["total_s"]})
    return rows


def stage_seconds(result: dict) -> dict[str, dict[str, float | None]]:
    """stage -> backend -> mean seconds over scenes, stages sorted, then "total"."""
    backends = result["backends"]
    stages = sorted({k for b in backends.values() for k in b["summary"]["stage_seconds"]})
    table = {stage: {name: b["summary"]["stage_seconds"].get(stage)
                     for name, b in backends.items()} for stage in stages}
    table["total"] = {name: b["summary"]["seconds_per_scene"] for name, b in backends.items()}
    return table


def format_cell(value, scale: float, fmt: str) -> str:
    """One table cell: value x scale in fmt, "-" when missing (terminal and Markdown)."""
    return "-" if value is None else fmt.format(value * scale)


def format_markdown_table(results: dict | Sequence[dict], row_header: str = "Backend") -> str:
    """The compare tables as GitHub Markdown, one per COMPARE_GROUPS group (docs/results.md);
    row_header titles the first column (groups.group_result rows are scene groups)."""
    rows = compare_rows(results)
    blocks = []
    for group, columns in COMPARE_GROUPS.items():
        headers = [row_header] + [h for _, h, _, _ in columns]
        lines = [f"**{group}**", "", "| " + " | ".join(headers) + " |",
                 "|" + "---|" * len(headers)]
        for row in rows:
            cells = [row["backend"]] + [format_cell(row[key], scale, fmt)
                                        for key, _, scale, fmt in columns]
            lines.append("| " + " | ".join(cells) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks) + "\n"


def read_eval_json(path: str | Path) -> dict:
    """Load an evaluation JSON written by evaluate_dataset."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputFileError(f"{path}: cannot read evaluation JSON ({exc}); pass a file written "
                             "by `real2sim eval --out`") from None
    if not isinstance(data, dict) or data.get("format") != "real2sim-eval":
        raise InputFileError(f"{path}: not a real2sim evaluation result (format "
                             f"{data.get('format') if isinstance(data, dict) else None!r})")
    return data
