"""diff_scene_json: exact for names, flags and the verdict, toleranced by unit for numbers; and
assert_scenes_close comparing the scene.json beside each MJCF."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from real2sim.testing import assert_scenes_close
from real2sim.testing.scene_json import diff_scene_json

SCENE = {
    "format": "real2sim-scene", "version": 1,
    "objects": [
        {"name": "object_00", "position": [0.1, 0.0, 0.02], "quaternion_wxyz": [1.0, 0, 0, 0],
         "box_extents": [0.05, 0.05, 0.04], "mass_kg": 0.08, "volume_m3": 0.00016,
         "observed_points": 2900, "convex_parts": 1, "flags": [],
         "latent": [0.5, -0.3, 0.0003, 0.2],
         "stability": {"translation_m": 0.0005, "rotation_deg": 0.09}},
        {"name": "object_01", "position": [-0.1, 0.0, 0.03], "quaternion_wxyz": [0.7, 0, 0, 0.7],
         "box_extents": [0.06, 0.06, 0.06], "mass_kg": 0.1, "volume_m3": 0.0002,
         "observed_points": 3400, "convex_parts": 2, "flags": ["hull_fallback"],
         "stability": {"translation_m": 0.0004, "rotation_deg": 0.3}},
    ],
    "validation": {"passed": True, "seconds": 2.0, "max_translation_m": 0.0005,
                   "max_rotation_deg": 0.3, "max_penetration_m": 0.0008, "warnings": [],
                   "has_nan": False},
    "fidelity": {"depth_mae_m": 0.0042, "depth_valid_pixels": 304792,
                 "per_object": {"object_00": {"mean_m": 0.0037, "points": 2906}}},
    "config": {"scene": {"density_kg_m3": 500.0}}, "versions": {"mujoco": "4.0.1"},
}


def edited(edit) -> dict:
    scene = copy.deepcopy(SCENE)
    edit(scene)
    return scene


def test_identical_and_within_tolerance_agree():
    assert diff_scene_json(SCENE, copy.deepcopy(SCENE)) == []
    assert diff_scene_json({"objects": []}, {"objects": []}) == []  # absent on both sides

    def small_changes(s):
        s["objects"][0]["position"][0] += 0.0005  # < pos_tol 1 mm
        s["objects"][0]["mass_kg"] *= 1.005  # < mass_rtol 1 %
        s["objects"][0]["observed_points"] += 20  # < rtol 2 %
        s["objects"][1]["quaternion_wxyz"] = [-0.7, 0, 0, -0.7]  # the same rotation
        s["validation"]["max_rotation_deg"] += 0.5  # < rot_tol 1 deg
        s["config"]["scene"]["density_kg_m3"] = 1000.0  # not compared: the MJCF has masses
        s["versions"]["mujoco"] = "9.9"
    assert diff_scene_json(SCENE, edited(small_changes)) == []
    s = edited(lambda s: s["objects"].reverse())  # objects are matched by name
    assert diff_scene_json(SCENE, s) == []


@pytest.mark.parametrize("edit, expected", [
    (lambda s: s["objects"][0]["flags"].append("voxel_remeshed"), "objects.object_00.flags"),
    (lambda s: s["validation"].update(passed=False), "validation.passed: A True B False"),
    (lambda s: s["validation"]["warnings"].append("penetration"), "validation.warnings"),
    (lambda s: s["validation"].update(has_nan=True), "validation.has_nan"),
    (lambda s: s["objects"].pop(0), "objects.object_00: only in A"),
    (lambda s: s["objects"][0].update(mass_kg=0.16), "objects.object_00.mass_kg: A 0.08 B 0.16"),
    (lambda s: s["objects"][1].update(convex_parts=3), "objects.object_01.convex_parts"),
    (lambda s: s["objects"][0]["position"].__setitem__(2, 0.025),
     "objects.object_00.position[2]"),
    (lambda s: s["objects"][1].update(quaternion_wxyz=[0.69, 0, 0, 0.72]),
     "objects.object_01.quaternion_wxyz: rotated"),
    (lambda s: s["objects"][0]["stability"].update(rotation_deg=1.5),
     "objects.object_00.stability.rotation_deg"),
    (lambda s: s["fidelity"].update(depth_mae_m=0.0063), "fidelity.depth_mae_m"),
    (lambda s: s["fidelity"].update(render_error="no GL"), "fidelity.render_error: only in B"),
    (lambda s: s["fidelity"]["per_object"].pop("object_00"),
     "fidelity.per_object.object_00: only in A"),
    (lambda s: s.update(version=2), "version: A 1 B 2"),
])
def test_each_difference_is_reported_by_path(edit, expected):
    lines = diff_scene_json(SCENE, edited(edit))
    assert len(lines) == 1 and lines[0].startswith(expected), lines


def write_scene(folder: Path, scene: dict | None) -> Path:
    folder.mkdir()
    (folder / "scene.xml").write_text("<mujoco><worldbody/></mujoco>")
    if scene is not None:
        (folder / "scene.json").write_text(json.dumps(scene))
    return folder


def test_assert_scenes_close_compares_scene_json(tmp_path):
    golden = write_scene(tmp_path / "golden", SCENE)
    assert_scenes_close(write_scene(tmp_path / "same", SCENE), golden)
    failed = edited(lambda s: s["validation"].update(passed=False))
    with pytest.raises(AssertionError, match=r"scene.json differs:\n  validation.passed"):
        assert_scenes_close(write_scene(tmp_path / "failed", failed), golden)
    with pytest.raises(AssertionError, match="scene.json: only in B"):
        assert_scenes_close(write_scene(tmp_path / "bare", None), golden)
    assert_scenes_close(tmp_path / "bare", tmp_path / "bare")  # neither has one: MJCF only


def test_a_latent_code_is_compared_as_one_vector():
    """A near-zero entry may move by more than its own rtol (0.0003 -> 0.00027, 10 %) when the
    code as a whole stays put; a code that moves by more than rtol of its length is reported."""
    def nudge(scale):
        def edit(scene):
            latent = scene["objects"][0]["latent"]
            latent[2] *= 0.9
            latent[0] += scale
        return edit
    assert diff_scene_json(edited(nudge(0.0)), SCENE) == []
    assert diff_scene_json(edited(nudge(0.005)), SCENE) == []
    (only,) = diff_scene_json(edited(nudge(0.05)), SCENE)
    assert only.startswith("objects.object_00.latent:")
