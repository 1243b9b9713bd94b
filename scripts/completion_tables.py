"""Per-layout and per-split comparison of backends from `real2sim eval --out` files (issue 12).

    .venv/bin/python scripts/completion_tables.py A.json [B.json ...]

Prints one markdown table: a row per (group, backend), groups = layouts, seen / held-out
objects, all; columns DHD, chamfer, volume IoU, mIoU@0.3/0.5/0.7, stable share, s/scene.
Backends of several files are merged (same data set expected).
"""
from __future__ import annotations

import sys

from real2sim.eval.groups import SPLIT_TITLES, summarise_groups
from real2sim.eval.report import read_eval_json

COLUMNS = (("DHD mm", "dhd_m", 1000.0, 1), ("Chamfer mm", "chamfer_m", 1000.0, 1),
           ("Vol IoU", "volumetric_iou", 1.0, 2), ("mIoU@0.3", "miou@0.3", 1.0, 2),
           ("mIoU@0.5", "miou@0.5", 1.0, 2), ("mIoU@0.7", "miou@0.7", 1.0, 2),
           ("stable", "physics_pass_rate", 100.0, 0), ("s/scene", "seconds_per_scene", 1.0, 2))


def grouped(backends: dict) -> dict[str, dict[str, dict]]:
    """{group title: {backend: summary}} over every backend's layouts, splits and all."""
    out: dict[str, dict[str, dict]] = {}
    for name, entry in backends.items():
        groups = entry.get("groups") or summarise_groups(entry["scenes"])
        for layout, summary in groups.get("layout", {}).items():
            out.setdefault(f"{layout} ({summary['n_scenes']})", {})[name] = summary
        for split, summary in groups.get("split", {}).items():
            title = f"{SPLIT_TITLES.get(split, split)} ({summary['n_scenes']})"
            out.setdefault(title, {})[name] = summary
        out.setdefault(f"all ({entry['summary']['n_scenes']})", {})[name] = entry["summary"]
    return out


def table(backends: dict) -> str:
    lines = ["| group | backend | " + " | ".join(c[0] for c in COLUMNS) + " |",
             "|---|---|" + "---|" * len(COLUMNS)]
    for title, rows in grouped(backends).items():
        for name, summary in rows.items():
            cells = [f"{summary.get(key, float('nan')) * scale:.{digits}f}"
                     for _, key, scale, digits in COLUMNS]
            lines.append(f"| {title} | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(paths: list[str]) -> None:
    backends: dict = {}
    for path in paths:
        backends.update(read_eval_json(path)["backends"])
    print(table(backends))


if __name__ == "__main__":
    main(sys.argv[1:])
