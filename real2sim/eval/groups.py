"""Evaluation results per scene group: per layout (sparse, clutter, stack, bin, edge) and per
object split (scenes of seen objects, scenes whose library meshes are all held out). Data
only; the CLI renders it (real2sim_cli.render_eval)."""
from __future__ import annotations

from typing import Sequence

from real2sim.eval.report import summarise_scenes

GROUP_KEYS = ("layout", "split")  # scene-record keys that runner.evaluate_dataset fills
SPLIT_TITLES = {"train": "seen objects", "heldout": "held-out objects"}


def summarise_groups(records: list[dict], thresholds: Sequence[float] = (0.3, 0.5, 0.7)
                     ) -> dict[str, dict[str, dict]]:
    """{"layout": {name: summary}, "split": {"train" | "heldout": summary}}, each summary as
    report.summarise_scenes over the scenes of that group; groups sorted by name."""
    groups: dict[str, dict[str, dict]] = {}
    for key in GROUP_KEYS:
        names = sorted({str(r.get(key, "unknown")) for r in records})
        groups[key] = {name: summarise_scenes([r for r in records
                                               if str(r.get(key, "unknown")) == name],
                                              thresholds) for name in names}
    return groups


def group_result(result: dict, backend: str) -> dict:
    """An evaluation-result-shaped dict whose "backends" are the groups of one backend
    (layouts, then "seen objects" / "held-out objects", then "all"), so the compare tables
    (report.compare_rows, format_markdown_table) print one row per group."""
    entry = result["backends"][backend]
    groups = entry.get("groups") or summarise_groups(entry["scenes"])
    rows = {f"{name} ({g['n_scenes']})": {"summary": g}
            for name, g in groups.get("layout", {}).items()}
    rows.update({f"{SPLIT_TITLES.get(name, name)} ({g['n_scenes']})": {"summary": g}
                 for name, g in groups.get("split", {}).items()})
    rows[f"all ({entry['summary']['n_scenes']})"] = {"summary": entry["summary"]}
    return {"backends": rows}
