"""Human-readable views of a SceneDiff: a rich table for the terminal, plain text for asserts."""
from __future__ import annotations

from typing import Any

from rich import box
from rich.console import Console
from rich.table import Table

from real2sim.sim.diff import SceneDiff

_KIND_STYLE = {"added": "green", "removed": "red", "changed": "yellow"}


def format_value(value: Any, digits: int = 6) -> str:
    """Numbers with `digits` significant digits, lists in brackets, None as '-'."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    if isinstance(value, list):
        return "[" + ", ".join(format_value(v, digits) for v in value) + "]"
    return str(value)


def format_delta(delta: float | None, unit: str) -> str:
    """'2 mm' style text: metres below 1 m as mm, relative values as percent."""
    if delta is None:
        return "-"
    if unit == "m" and delta < 1.0:
        return f"{delta * 1000:.4g} mm"
    if unit == "rel":
        return f"{delta * 100:.4g} %"
    return f"{delta:.4g} {unit}".rstrip()


def summarize_diff(diff: SceneDiff) -> str:
    """One line: 'equal within tolerance' or the counts of added / removed / changed."""
    if diff.equal:
        return f"{diff.a} and {diff.b} are equal within tolerance"
    counts = diff.counts()
    return (f"{diff.a} vs {diff.b}: {counts['added']} added, {counts['removed']} removed, "
            f"{counts['changed']} changed")


def render_diff(diff: SceneDiff, console: Console | None = None,
                max_rows: int | None = None) -> Table:
    """A rich Table with one row per change: element, name, field, A, B, delta, tolerance.

    Added and removed elements show "added" / "removed" (green / red) in the field column.
    console: also print to it (the summary line alone when the scenes are equal).
    max_rows: show at most this many rows and a final '... N more' row (None shows all).
    """
    table = Table(title=summarize_diff(diff), title_justify="left", box=box.SIMPLE_HEAD)
    for column in ("element", "name", "field", "A", "B", "delta", "tol"):
        wide = column in ("name", "A", "B")  # only these may wrap; the rest stay one word
        table.add_column(column, overflow="fold", no_wrap=not wide, ratio=2 if wide else None,
                         justify="right" if column in ("delta", "tol") else "left")
    rows = diff.changes if max_rows is None else diff.changes[:max_rows]
    for c in rows:
        label = c.field if c.kind == "changed" else f"[{_KIND_STYLE[c.kind]}]{c.kind}[/]"
        tol = "-" if c.tol is None else format_delta(c.tol, c.unit)
        table.add_row(c.element, c.name, label, format_value(c.a, 4), format_value(c.b, 4),
                      format_delta(c.delta, c.unit), tol)
    if len(rows) < len(diff.changes):
        table.add_row("...", f"{len(diff.changes) - len(rows)} more", "", "", "", "", "")
    if console is not None:
        console.print(f"[green]{summarize_diff(diff)}[/]" if diff.equal else table)
    return table


def format_diff_text(diff: SceneDiff, max_lines: int = 50) -> str:
    """Plain text (no colour, no table borders) for AssertionError messages and logs."""
    lines = [summarize_diff(diff)]
    for c in diff.changes[:max_lines]:
        if c.kind == "changed":
            within = "" if c.tol is None else f" > tol {format_delta(c.tol, c.unit)}"
            lines.append(f"  changed {c.element} {c.name!r} {c.field}: A={format_value(c.a)} "
                         f"B={format_value(c.b)} delta={format_delta(c.delta, c.unit)}{within}")
        else:
            detail = c.b if c.kind == "added" else c.a
            where = "only in B" if c.kind == "added" else "only in A"
            lines.append(f"  {c.kind} {c.element} {c.name!r} ({where}): {detail}")
    if len(diff.changes) > max_lines:
        lines.append(f"  ... {len(diff.changes) - max_lines} more changes")
    return "\n".join(lines)
