"""The terminal table of `real2sim diff`: one line per change, readable at 80 columns.

Rows are grouped under a bold line per element kind; names and fields are never cut. Values
are compact: positions in mm (whole mm from 10 cm on), quaternions, directions and colours to two decimals on one line,
tensors and bounds by shape (the numbers are in `--json`), mesh hashes by their first 10 hex
digits. Only the A and B cells are shortened (with "…") when a terminal is too narrow.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from rich import box
from rich.console import Console
from rich.table import Table

from real2sim.sim.diff import FIELDS, Change, SceneDiff
from real2sim.sim.diff_report import format_delta, format_value, summarize_diff

_KIND_STYLE = {"added": "green", "removed": "red", "changed": "yellow"}
_HOW = {(element, name): how for element, fields in FIELDS.items() for name, how, _ in fields}
_MIN_VALUE_WIDTH = 4  # A and B keep at least this many characters however narrow the terminal


def _number(value: float, decimals: int) -> str:
    text = f"{value:.{decimals}f}"
    text = text.rstrip("0").rstrip(".") if "." in text else text
    return "0" if text in ("", "-0") else text


def format_compact(change: Change, value: Any) -> str:
    """One change's A or B value on one short line (see the module docstring)."""
    if value is None or isinstance(value, (str, bool)) or change.kind != "changed":
        text = format_value(value, 4)
        return text[:10] if change.field == "hash" and value is not None else text
    array = np.asarray(value, dtype=float)
    if array.size > 4:
        return "x".join(str(n) for n in array.shape) + " values"
    how = _HOW.get((change.element, change.field), "rel")
    if change.unit == "m":  # positions: millimetres, 0.1 mm below 10 cm (delta is exact)
        parts = [_number(v * 1000.0, 1 if abs(v) < 0.1 else 0) for v in array.ravel()]
    elif how in ("rot", "dir") or change.unit == "":  # unit quaternions, axes, colours
        parts = [_number(v, 2) for v in array.ravel()]
    else:
        parts = [f"{v:.4g}" for v in array.ravel()]
    return ",".join(parts)


def tolerance_caption(diff: SceneDiff) -> str:
    """The tolerances a change had to exceed, in one line (the table has no tol column)."""
    tol = diff.tolerances
    return (f"tol: pos {format_delta(tol['pos_tol'], 'm')}, rot "
            f"{format_delta(tol['rot_tol_deg'], 'deg')}, mass {format_delta(tol['mass_rtol'], 'rel')}"
            f", geom {format_delta(tol['geom_rtol'], 'rel')}; positions in mm")


def render_diff(diff: SceneDiff, console: Console | None = None, max_rows: int | None = None,
                width: int | None = None) -> Table:
    """A rich Table with one line per change (name, field, A, B, delta) under one line per
    element kind; added and removed elements say so (green / red) in the field column.

    console: also print to it, after the summary line (which alone is printed when the scenes
    are equal).
    max_rows: show at most this many changes and a final '... N more' line (None: all).
    width: the terminal width to fit (default the console's, else 80).
    """
    width = width or (console.width if console is not None else 80)
    shown = diff.changes if max_rows is None else diff.changes[:max_rows]
    rows = [(c, c.name, c.field if c.kind == "changed" else c.kind, format_compact(c, c.a),
             format_compact(c, c.b), format_delta(c.delta, c.unit)) for c in shown]
    fixed = [max([len(r[k]) for r in rows] + [len(h), 6]) for k, h in ((1, "name"),
                                                                       (2, "field"), (5, "delta"))]
    # columns are two spaces apart (a divider and one padding); A and B share what is left
    value_width = max(_MIN_VALUE_WIDTH, (width - sum(fixed) - 2 * 4) // 2)
    table = Table(caption=tolerance_caption(diff), caption_justify="left", box=box.SIMPLE_HEAD,
                  show_edge=False, padding=(0, 1, 0, 0))
    table.add_column("name", no_wrap=True)
    table.add_column("field", no_wrap=True)
    for header in ("A", "B"):
        table.add_column(header, no_wrap=True, overflow="ellipsis", max_width=value_width)
    table.add_column("delta", no_wrap=True, justify="right")
    element = None
    for change, name, field, a, b, delta in rows:
        if change.element != element:
            element = change.element
            table.add_row(f"[bold]{element}[/]", "", "", "", "")
        if change.kind != "changed":
            field = f"[{_KIND_STYLE[change.kind]}]{field}[/]"
        table.add_row(name, field, a, b, delta)
    if len(shown) < len(diff.changes):
        table.add_row("...", f"{len(diff.changes) - len(shown)} more", "", "", "")
    if console is not None:
        if diff.equal:
            console.print(f"[green]{summarize_diff(diff)}[/]")
        else:
            console.print(summarize_diff(diff), highlight=False)
            console.print(table)
    return table
