"""Plain-text views of a SceneDiff for assertion messages and logs (no colour, no tables).

The terminal table of `real2sim diff` is drawn by the CLI (real2sim_cli/render_diff.py) from
the same formatters.
"""
from __future__ import annotations

from typing import Any

from real2sim.sim.diff import SceneDiff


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
