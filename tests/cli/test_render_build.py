"""`real2sim build`'s summary: one whole line per object at 80 columns, flags listed below."""
from __future__ import annotations

import copy
import json
from pathlib import Path
from types import SimpleNamespace

from rich.console import Console

from real2sim_cli.render_build import print_build_summary

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "example_dreamup3d_completion" / "scene.json"


def test_build_summary_fits_80_columns_with_whole_names_and_flags():
    scene = json.loads(GOLDEN.read_text())
    scene = copy.deepcopy(scene)
    scene["objects"][0]["flags"] = ["touches_image_border", "learned_shape_fallback",
                                    "thin_object", "occluded"]
    result = SimpleNamespace(scene=scene, timings_s={"perception": 1.0, "geometry": 2.0,
                                                     "geometry.decompose": 1.5},
                             warnings=["a warning"])
    out = Console(record=True, width=80, color_system=None)
    err = Console(record=True, width=80, color_system=None, stderr=True)
    print_build_summary(result, Path("out"), out, err)
    lines = out.export_text().splitlines()
    assert all(len(line) <= 80 for line in lines), "\n".join(lines)
    for obj in scene["objects"]:
        row = [line for line in lines if line.lstrip().startswith(obj["name"] + " ")]
        assert len(row) == 1, "\n".join(lines)  # the name whole, the row on one line
        x, y, z = (round(1000 * v) for v in obj["position"])
        assert f"{x:+d},{y:+d},{z:+d}" in row[0]
    flags = ", ".join(scene["objects"][0]["flags"])
    assert f"{scene['objects'][0]['name']}: {flags}" in " ".join(lines)
    assert "3.0 s" in lines[-1] and "a warning" in err.export_text()


def test_summary_names_the_collision_geometry_and_a_repair():
    from real2sim_cli.render_build import build_summary_table, validation_line
    scene = json.loads(GOLDEN.read_text())
    out = Console(record=True, width=80, color_system=None)
    out.print(build_summary_table(scene, "scene.xml"))
    text = out.export_text()
    kinds = {obj["collision"]["type"] for obj in scene["objects"]}
    assert kinds - {"mesh"} and "mesh" in kinds  # the golden example has both
    assert all(kind in text for kind in kinds - {"mesh"}) and "hulls" in text
    val = {"passed": True, "repaired": True, "moved": ["object_03"], "max_translation_m": 0.002,
           "max_rotation_deg": 0.5, "push": {"passed": False}}
    line = validation_line(val, 5)
    assert "after repair (object_03 settled)" in line and "push test FAILED" in line
    failed = validation_line({**val, "passed": False, "repaired": False, "push": None}, 5)
    assert "FAILED" in failed and "object_03 moved" in failed
