"""Terminal output of `real2sim build` and `real2sim validate`, readable at 80 columns.

The build table has one line per object: name (never cut), position and box extents in mm,
mass, collision geometry (a primitive's kind or the hull count) and how far the object was
moved from its photographed pose (overlap resolution and repair); each object's flags follow
the table, one line each,
so a long flag list never wraps a row.
"""
from __future__ import annotations

from pathlib import Path

from rich import box
from rich.console import Console
from rich.table import Table

from real2sim.types import StabilityReport


def _hulls(count: int) -> str:
    return f"{count} hull" if count == 1 else f"{count} hulls"


def _mm(values, sep: str, signed: bool = False) -> str:
    return sep.join(f"{1000 * v:{'+' if signed else ''}.0f}" for v in values)


def build_summary_table(scene: dict, title: str) -> Table:
    """One line per object of scene.json's "objects" (see the module docstring)."""
    table = Table(title=title, title_justify="left", box=box.SIMPLE_HEAD, show_edge=False)
    table.add_column("object", no_wrap=True)
    for header in ("position mm", "extents mm", "mass kg", "collision", "moved mm/deg"):
        table.add_column(header, no_wrap=True, justify="right")
    for obj in scene["objects"]:
        kind = obj.get("collision", {}).get("type", "mesh")
        moved = obj.get("displacement_from_photo", {})
        table.add_row(obj["name"], _mm(obj["position"], ",", signed=True),
                      _mm(obj["box_extents"], "x"), f"{obj['mass_kg']:.3f}",
                      _hulls(obj["convex_parts"]) if kind == "mesh" else kind,
                      f"{1000 * moved.get('translation_m', 0):.1f}/"
                      f"{moved.get('rotation_deg', 0):.1f}")
    return table


def validation_line(val: dict, n_objects: int) -> str:
    """The verdict line: passed / repaired / FAILED, the worst settle drift and the objects
    that moved, and the push test when it failed."""
    verdict = "[green]passed[/]" if val["passed"] else "[yellow]FAILED[/]"
    if val["passed"] and val.get("repaired"):
        verdict += f" after repair ({', '.join(val.get('moved', []))} settled)"
    elif not val["passed"] and val.get("moved"):
        verdict += f" ({', '.join(val['moved'])} moved)"
    push = val.get("push")
    if push and not push["passed"]:
        verdict += " [yellow]push test FAILED[/]"
    return (f"validation {verdict}; drift {1000 * val['max_translation_m']:.1f} mm / "
            f"{val['max_rotation_deg']:.1f} deg; {n_objects} objects")


def print_build_summary(result, target: Path, out: Console, err: Console) -> None:
    """The object table, each object's flags, the validation verdict and total time, then
    the build's warnings on `err`."""
    scene = result.scene
    out.print(build_summary_table(scene, str(target / "scene.xml")))
    for obj in scene["objects"]:
        if obj["flags"]:
            out.print(f"{obj['name']}: {', '.join(obj['flags'])}", highlight=False)
    total = sum(v for k, v in result.timings_s.items() if "." not in k)
    out.print(f"{validation_line(scene['validation'], len(scene['objects']))}; {total:.1f} s")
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
