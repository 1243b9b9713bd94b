"""Bounded repair (a damped settle within 1 cm / 5 deg, then re-validation) and the push test."""
from __future__ import annotations

import dataclasses
import functools

import pytest
import trimesh

from real2sim.config import BuildConfig, SceneConfig, ValidationConfig
from real2sim.pipeline import _repair
from real2sim.sim.repair import push_test, settle_bounded
from real2sim.sim.stability import check_stability
from real2sim.sim.write import load_model, place_and_write_scene

from sim_scenes import example_scene

CFG = ValidationConfig(seconds=1.0)


def _lifted(dz_m: float, index: int = 1):
    table, objects, intrinsics, cam = example_scene()
    pose = objects[index].table_from_body.copy()
    pose[2, 3] += dz_m
    objects[index] = dataclasses.replace(objects[index], table_from_body=pose)
    write = functools.partial(place_and_write_scene, table, intrinsics=intrinsics,
                              table_from_cam=cam, cfg=SceneConfig())
    return objects, write


def test_settle_is_bounded_and_names_what_moved_too_far(tmp_path):
    objects, write = _lifted(0.004)
    small = settle_bounded(write(objects=objects, out_dir=tmp_path / "a")[0], CFG)
    assert small.within_bounds and small.moved == []
    assert small.translation_m["object_01"] == pytest.approx(0.004, abs=1e-3)
    objects, write = _lifted(0.2)
    big = settle_bounded(write(objects=objects, out_dir=tmp_path / "b")[0], CFG)
    assert not big.within_bounds and big.moved == ["object_01"]


def test_pipeline_repair_rewrites_and_revalidates(tmp_path):
    # A 4 mm drop fails a 2 mm drift limit; the repair settles it and the scene passes.
    cfg = dataclasses.replace(BuildConfig(), validation=dataclasses.replace(
        CFG, max_translation_m=0.002))
    objects, write = _lifted(0.004)
    write = functools.partial(write, out_dir=tmp_path)
    xml, placed = write(objects=objects)
    first = check_stability(xml, cfg.validation)
    assert not first.passed
    xml, repaired, again, checks = _repair(xml, placed, first, write, cfg, None)
    assert again.passed and checks == {"repaired": True, "moved": ["object_01"]}
    assert repaired[1].repair_table[0] == pytest.approx(0.004, abs=1e-3)
    objects, write = _lifted(0.2)
    write = functools.partial(write, out_dir=tmp_path / "far")
    xml, placed = write(objects=objects)
    *_, checks = _repair(xml, placed, check_stability(xml, cfg.validation), write, cfg, None)
    assert checks["repair_failed"] and checks["moved"] == ["object_01"]


def test_repair_revalidates_the_state_that_came_to_rest(tmp_path):
    # The re-write keeps the placement's bases and pads and skips re-placement: bases derived
    # again at a settled (slightly tilted) pose differ, and the re-validated scene would not
    # be the one that settled (heldout bin scene 58 failed so: a wall-leaning object lost its
    # base and fell 16 deg in the re-validation of a repair that stood).
    cfg = dataclasses.replace(BuildConfig(), validation=dataclasses.replace(
        CFG, max_translation_m=0.002))
    calls = []

    def prepare(placed):
        calls.append(len(placed))
        base = trimesh.creation.box((0.05, 0.08, 0.002))
        base.apply_translation((0.0, 0.0, -0.019))
        return [dataclasses.replace(o, base_part=base) if o.name == "object_01" else o
                for o in placed]

    objects, write = _lifted(0.004)
    write = functools.partial(write, out_dir=tmp_path, prepare=prepare)
    xml, placed = write(objects=objects)
    xml, repaired, again, checks = _repair(xml, placed, check_stability(xml, cfg.validation),
                                           write, cfg, None)
    assert checks["repaired"] and again.passed and calls == [3]
    assert repaired[1].base_part is placed[1].base_part
    model = load_model(xml)
    assert model.geom("object_01_base").bodyid == model.body("object_01").id
    body_z = model.body_pos[model.body("object_01").id][2]
    assert body_z == pytest.approx(repaired[1].table_from_body[2, 3], abs=1e-6)


def test_repair_places_the_settled_poses_again_when_the_state_as_settled_fails(
        tmp_path, monkeypatch):
    # The damping can slow a fall so much that the settle stays within the bounds and the
    # scene as settled still falls; placed again at the settled poses (bases and supports
    # derived anew) it may stand. Here only a re-placed write passes re-validation.
    import real2sim.sim.stability as stability_module
    cfg = dataclasses.replace(BuildConfig(), validation=dataclasses.replace(
        CFG, max_translation_m=0.002))
    objects, write = _lifted(0.004)
    writes = []

    def recording_write(objects, as_placed=False):
        writes.append(as_placed)
        return write(objects=objects, out_dir=tmp_path, as_placed=as_placed)

    xml, placed = recording_write(objects)
    first = check_stability(xml, cfg.validation)
    real_check = stability_module.check_stability

    def check(xml_path, cfg, *args, **kwargs):
        report = real_check(xml_path, cfg, *args, **kwargs)
        return report if not writes[-1] else dataclasses.replace(report, passed=False)

    monkeypatch.setattr(stability_module, "check_stability", check)
    xml, repaired, again, checks = _repair(xml, placed, first, recording_write, cfg, None)
    assert checks == {"repaired": True, "moved": ["object_01"]} and again.passed
    assert writes == [False, True, False]


def test_push_keeps_a_resting_scene_and_catches_a_falling_object(tmp_path):
    objects, write = _lifted(0.0)
    pushed = push_test(write(objects=objects, out_dir=tmp_path / "a")[0], CFG)
    assert pushed["passed"] and pushed["fell"] == [] and not pushed["has_nan"]
    assert pushed["max_speed_m_s"] < 0.2
    objects, write = _lifted(0.2)  # the table box always reaches under every object: drop it
    assert push_test(write(objects=objects, out_dir=tmp_path / "b")[0], CFG)["fell"] == [
        "object_01"]
