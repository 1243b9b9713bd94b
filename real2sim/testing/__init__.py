"""Helpers for users' own test suites: compare a built scene with an expected one.

    from real2sim.testing import assert_scenes_close
    assert_scenes_close("out/scene", "tests/golden/kitchen", pos_tol=0.002)

The pytest plugin (real2sim.testing.plugin, auto-loaded) adds the `golden_scene` fixture and
the `--update-golden` option. Heavy imports (numpy, mujoco) happen on first use only, because
pytest loads the plugin, and with it this package, in every test run of the environment.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from real2sim.sim.diff import SceneDiff

__all__ = ["assert_scenes_close"]


def assert_scenes_close(a: str | Path, b: str | Path, pos_tol: float = 0.001,
                        rot_tol: float = 1.0, mass_rtol: float = 0.01, geom_rtol: float = 0.01,
                        exact_mesh: bool = False, param_rtol: float = 1e-4,
                        json_rtol: float = 0.02, max_lines: int = 50) -> "SceneDiff":
    """Raise AssertionError with a readable diff unless scenes A and B agree within tolerance.

    a, b: MJCF files or scene folders (with scene.xml). pos_tol metres, rot_tol degrees,
    mass_rtol / geom_rtol / param_rtol relative; see real2sim.sim.diff.diff_scenes.
    The scene.json beside each MJCF (when either has one) must agree too: names, flags and the
    validation verdict exactly, numbers within pos_tol / rot_tol / mass_rtol by unit, else
    json_rtol (real2sim.testing.scene_json).
    Returns the (empty) SceneDiff when they agree. MuJoCo compile errors raise SimulationError.
    """
    from real2sim.sim.diff import diff_scenes, resolve_scene_xml
    from real2sim.sim.diff_report import format_diff_text
    from real2sim.testing.scene_json import diff_scene_json_files

    diff = diff_scenes(a, b, pos_tol=pos_tol, rot_tol_deg=rot_tol, mass_rtol=mass_rtol,
                       geom_rtol=geom_rtol, exact_mesh=exact_mesh, param_rtol=param_rtol)
    json_lines = diff_scene_json_files(resolve_scene_xml(a).parent, resolve_scene_xml(b).parent,
                                       pos_tol=pos_tol, rot_tol=rot_tol, mass_rtol=mass_rtol,
                                       rtol=json_rtol)
    if not diff.equal or json_lines:
        text = ["scenes differ beyond tolerance"]
        if not diff.equal:
            text.append(format_diff_text(diff, max_lines=max_lines))
        if json_lines:
            more = len(json_lines) - max_lines
            text.append("scene.json differs:")
            text += [f"  {line}" for line in json_lines[:max_lines]]
            text += [f"  ... and {more} more"] * (more > 0)
        raise AssertionError("\n".join(text))
    return diff
