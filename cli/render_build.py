"""Terminal output of `real2sim build` and `real2sim validate`, readable at 80 columns.

The build table has one line per object: name (never cut), position and box extents in mm,
mass, convex parts and settle drift; each object's flags follow the table, one line each,
so a long flag list never wraps a row.
"""
from __future__ import annotations

from pathlib import Path

from rich import box
from rich.console import Console
from rich.table import Table

from real2sim.types import StabilityReport


def _mm(values, sep: str, signed: bool = False) -> str:
    return sep.join(f"{1000 * v:{'+' if signed else ''}.0f}" for v in values)


def build_summary_table(scene: dict, title: str) -> Table:
    """One line per object of scene.json's "objects" (see the module docstring)."""
    table = Table(title=title, title_justify="left", box=box.SIMPLE_HEAD, show_edge=False)
    table.add_column("object", no_wrap=True)
    for header in ("position mm", "extents mm", "mass kg", "parts", "drift mm/deg"):
        table.add_column(header, no_wrap=True, justify="right")
    for obj in scene["objects"]:
        st = obj["stability"]
        table.add_row(obj["name"], _mm(obj["position"], ",", signed=True),
                      _mm(obj["box_extents"], "x"), f"{obj['mass_kg']:.3f}",
                      str(obj["convex_parts"]),
                      f"{1000 * (st['translation_m'] or 0):.1f}/{st['rotation_deg'] or 0:.1f}")
    return table


def print_build_summary(result, target: Path, out: Console, err: Console) -> None:
    """The object table, each object's flags, the validation verdict and total time, then
    the build's warnings on `err`."""
    scene = result.scene
    out.print(build_summary_table(scene, str(target / "scene.xml")))
    for obj in scene["objects"]:
        if obj["flags"]:
            out.print(f"{obj['name']}: {', '.join(obj['flags'])}", highlight=False)
    val = scene["validation"]
    verdict = "[green]passed[/]" if val["passed"] else "[yellow]FAILED[/]"
    total = sum(v for k, v in result.timings_s.items() if "." not in k)
    out.print(f"validation {verdict}; {len(scene['objects'])} objects; {total:.1f} s")
    for warning in result.warnings:
        err.print(f"[yellow]warning:[/] {warning}")


def print_stability_report(report: StabilityReport, path: Path, out: Console) -> None:
    """Per-body drift table of `real2sim validate`, then penetration, warnings and verdict."""
    table = Table(title=str(path))
    for col in ("body", "translation (mm)", "rotation (deg)"):
        table.add_column(col)
    for name in sorted(report.translation_m):
        table.add_row(name, f"{1000 * report.translation_m[name]:.2f}",
                      f"{report.rotation_deg[name]:.2f}")
    out.print(table)
    out.print(f"max penetration {1000 * report.max_penetration_m:.2f} mm; warnings: "
              f"{', '.join(report.warnings) or 'none'}; NaN: {report.has_nan}")
    out.print("[green]passed[/]" if report.passed else "[red]failed[/]")
