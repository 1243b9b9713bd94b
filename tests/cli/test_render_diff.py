"""`real2sim diff`'s table: every change on one line of an 80-column terminal, names whole."""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from rich.console import Console

from real2sim.sim.diff import diff_scenes
from real2sim_cli.render_diff import render_diff

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "fixed_meshes"


@pytest.fixture
def edited_diff(tmp_path: Path):
    """The golden scene against a copy with object_00 moved 2 mm and turned, object_01 heavier
    and object_02 removed: changes of bodies, geoms (long names), inertia tensors and removals."""
    other = tmp_path / "b"
    shutil.copytree(GOLDEN, other)
    xml = (other / "scene.xml").read_text()
    xml = xml.replace('<body name="object_00" pos="-0.1 0 0.03">',
                      '<body name="object_00" pos="-0.098 0 0.03" quat="0.996 0 0 0.0872">')
    xml = re.sub(r'(<body name="object_01".*?mass=")([0-9.]+)(" diaginertia=")([^"]+)',
                 lambda m: (m.group(1) + str(2 * float(m.group(2))) + m.group(3)
                            + " ".join(str(2 * float(v)) for v in m.group(4).split())),
                 xml, flags=re.S)
    xml = re.sub(r'\s*<body name="object_02".*?</body>', "", xml, flags=re.S)
    (other / "scene.xml").write_text(xml)
    return diff_scenes(GOLDEN, other)


def rendered_lines(diff, width: int = 80) -> list[str]:
    console = Console(record=True, width=width, color_system=None)
    render_diff(diff, console)
    return console.export_text().splitlines()


def test_every_change_is_one_whole_line_at_80_columns(edited_diff):
    fields = {c.field for c in edited_diff.changes}
    assert {"world_pos", "world_quat", "inertia", ""} <= fields  # the hard cases are present
    lines = rendered_lines(edited_diff)
    assert all(len(line) <= 80 for line in lines), "\n".join(lines)
    for change in edited_diff.changes:
        label = change.field or change.kind
        rows = [line for line in lines if re.match(rf"\s*{re.escape(change.name)}\s+"
                                                   rf"{re.escape(label)}\s", line)]
        assert rows, f"no whole line for {change.name} {label} in:\n" + "\n".join(lines)
    assert "…" not in " ".join(line.split()[0] for line in lines if line.strip())


def test_values_are_compact(edited_diff):
    text = "\n".join(rendered_lines(edited_diff))
    assert "-100,0,30" in text and "-98,0,30" in text  # positions in mm
    assert "1,0,0,0" in text and "1,0,0,0.09" in text  # quaternion to two decimals
    assert "3x3 values" in text and "2 mm" in text and "removed" in text
    assert "tol: pos 1 mm, rot 1 deg" in text


def test_equal_scenes_print_one_line_and_narrow_terminals_shorten_only_values(edited_diff):
    assert " ".join(rendered_lines(diff_scenes(GOLDEN, GOLDEN))).endswith(
        "equal within tolerance")
    lines = rendered_lines(edited_diff, width=64)
    for change in edited_diff.changes:
        assert any(line.lstrip().startswith(change.name) for line in lines)
    assert render_diff(edited_diff, max_rows=2).row_count <= 4  # element lines + "... more"
