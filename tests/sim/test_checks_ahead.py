"""Default-options check and push test started beside the settle check (sim/checks_ahead.py)."""
from __future__ import annotations

import dataclasses
import functools

from real2sim.config import SceneConfig, ValidationConfig
from real2sim.sim.checks_ahead import ChecksAhead
from real2sim.sim.repair import push_test
from real2sim.sim.stability import check_stability
from real2sim.sim.write import place_and_write_scene

from sim_scenes import example_scene

CFG = ValidationConfig(seconds=0.5)


def _written(tmp_path, dz_m: float = 0.0):
    table, objects, intrinsics, cam = example_scene()
    pose = objects[1].table_from_body.copy()
    pose[2, 3] += dz_m
    objects[1] = dataclasses.replace(objects[1], table_from_body=pose)
    write = functools.partial(place_and_write_scene, table, intrinsics=intrinsics,
                              table_from_cam=cam, cfg=SceneConfig(), out_dir=tmp_path)
    return write(objects=objects)[0]


def test_started_checks_answer_as_the_checks_in_order(tmp_path):
    xml = _written(tmp_path)
    ahead = ChecksAhead(CFG)
    try:
        ahead.start(xml)
        assert ahead.default_options(xml) == check_stability(xml, CFG, options="default")
        assert ahead.push(xml) == push_test(xml, CFG)
    finally:
        ahead.close()


def test_a_rewritten_scene_is_checked_anew_not_answered_from_the_old_file(tmp_path):
    xml = _written(tmp_path)
    ahead = ChecksAhead(CFG)
    try:
        ahead.start(xml)
        before = ahead.default_options(xml)
        dropped = _written(tmp_path, dz_m=0.05)  # same path, object_01 5 cm up: it falls
        assert dropped == xml
        after = ahead.default_options(xml)
        assert after == check_stability(xml, CFG, options="default")
        assert max(after.translation_m.values()) > max(before.translation_m.values()) + 0.03
        assert after != before
    finally:
        ahead.close()


def test_nothing_is_started_for_checks_switched_off(tmp_path):
    xml = _written(tmp_path)
    ahead = ChecksAhead(dataclasses.replace(CFG, default_options=False, push_test=False))
    try:
        ahead.start(xml)
        assert ahead._runs and all(f is None for f in next(iter(ahead._runs.values())))
        assert ahead.push(xml) == push_test(xml, ahead.cfg)  # asked anyway: run in order
    finally:
        ahead.close()
