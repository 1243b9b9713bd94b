"""Terminal tables of `real2sim eval`: the compare tables (backends as rows, one table per
COMPARE_GROUPS group, each fitting 80 columns), per-scene tables, stage timings, and the
object-matching accuracies of `eval --matching`. The numbers come from real2sim.eval."""
from __future__ import annotations

from typing import Sequence

from rich.console import Console
from rich.table import Table

from real2sim.eval.groups import group_result
from real2sim.eval.matching import METHODS
from real2sim.eval.report import (COMPARE_COLUMNS, COMPARE_GROUPS, compare_rows, format_cell,
                                  scene_rows, stage_seconds)


def make_compare_table(results: dict | Sequence[dict], group: str | None = None,
                       title: str | None = None, row_header: str = "Backend") -> Table:
    """Backends as rows, the metrics of one COMPARE_GROUPS group (all when None) as columns."""
    columns = COMPARE_COLUMNS if group is None else COMPARE_GROUPS[group]
    table = Table(title=title if title is not None else group)
    table.add_column(row_header, style="bold", no_wrap=True)
    for _, header, _, _ in columns:
        table.add_column(header, justify="right", no_wrap=True)
    for row in compare_rows(results):
        table.add_row(row["backend"], *[format_cell(row[key], scale, fmt)
                                        for key, _, scale, fmt in columns])
    return table


def make_stage_table(result: dict) -> Table:
    """Mean seconds per build stage (rows) for each backend (columns)."""
    table = Table(title="seconds per stage (mean over scenes)")
    table.add_column("Stage", style="bold")
    for backend in result["backends"]:
        table.add_column(backend, justify="right")
    for stage, per_backend in stage_seconds(result).items():
        table.add_row(stage, *[format_cell(v, 1.0, "{:.3f}") for v in per_backend.values()])
    return table


def make_scene_table(result: dict, backend: str) -> Table:
    """One backend's scenes (rows) with their main numbers."""
    table = Table(title=f"{backend}: per scene")
    for header in ("Scene", "DHD mm", "box IoU", "vol IoU", "P", "R", "Stable", "s"):
        table.add_column(header, justify="left" if header == "Scene" else "right", no_wrap=True)
    for r in scene_rows(result, backend):
        passed = r["passed"]
        table.add_row(r["scene"], format_cell(r["dhd_m"], 1000.0, "{:.1f}"),
                      format_cell(r["box_iou"], 1.0, "{:.2f}"),
                      format_cell(r["volumetric_iou"], 1.0, "{:.2f}"),
                      format_cell(r["precision"], 1.0, "{:.2f}"),
                      format_cell(r["recall"], 1.0, "{:.2f}"),
                      "-" if passed is None else ("yes" if passed else "no"),
                      format_cell(r["total_s"], 1.0, "{:.1f}"))
    return table


def print_report(result: dict, console: Console | None = None, compare: bool = False) -> None:
    """Print the results. compare=True: only the compare layout (backends as rows, metrics as
    columns, one table per COMPARE_GROUPS group like the paper's Tables I and III);
    compare=False: also per-scene tables of each backend and the stage timings."""
    console = Console() if console is None else console
    console.print(f"[bold]{result.get('data_dir', '')}[/]: {result.get('n_scenes', '?')} "
                  f"scenes, view {result.get('view', '?')}")
    if not compare:
        for backend in result["backends"]:
            console.print(make_scene_table(result, backend))
    for group in COMPARE_GROUPS:  # one table per group: each fits an 80-column terminal
        console.print(make_compare_table(result, group))
    if not compare:
        console.print(make_stage_table(result))
    print_group_tables(result, console)
    for backend, entry in result["backends"].items():
        for record in entry["scenes"]:
            if record.get("error"):
                console.print(f"[yellow]{backend} {record['scene']}: {record['error']}[/]")


def print_group_tables(result: dict, console: Console) -> None:
    """Per backend, the compare tables with one row per layout and per object split."""
    for backend, entry in result["backends"].items():
        if not entry.get("groups"):
            continue
        grouped = group_result(result, backend)
        for group in COMPARE_GROUPS:
            console.print(make_compare_table(grouped, group, f"{backend} by layout and split: "
                                             f"{group}", row_header="Scenes (n)"))


def print_matching_report(result: dict, console: Console) -> None:
    """The matching methods' accuracies beside chance, with the counts under the table."""
    summary = result["summary"]
    table = Table(title=f"object matching, views {result['views'][0]} -> {result['views'][1]} "
                        f"({result['backend']}; cf. paper Table II)")
    table.add_column("descriptor")
    table.add_column("accuracy", justify="right")
    table.add_column("correct", justify="right")
    for method, (_, _, _, title) in METHODS.items():
        entry = summary["methods"][method]
        acc = "-" if entry["accuracy"] is None else f"{100 * entry['accuracy']:.1f} %"
        table.add_row(title, acc, f"{entry['n_correct']}/{summary['n_objects']}")
    chance = "-" if summary["chance"] is None else f"{100 * summary['chance']:.1f} %"
    table.add_row("chance (uniform guess)", chance, "")
    console.print(table)
    skipped = ", ".join(f"{n} {why.replace('_', ' ')}"
                        for why, n in sorted(summary["skipped"].items())) or "none"
    rate = summary["gt_assignment_rate"]
    per_view = summary["seconds_per_view"]
    console.print(
        f"{summary['n_objects']} objects in {summary['n_scenes_counted']} of "
        f"{summary['n_scenes']} scenes counted; skipped: {skipped}; gt objects found by mask "
        f"IoU >= {result['matching_config']['min_mask_iou']}: "
        f"{'-' if rate is None else f'{100 * rate:.0f} %'}; "
        f"{'-' if per_view is None else f'{per_view:.2f}'} s per view", highlight=False)
