"""batch.json / batch.csv writing, completeness of a scene folder, and a job's failure records
(a capture's failure is a record with `real2sim build`'s exit code, never an exception)."""
from __future__ import annotations

import csv
import json

import pytest

from real2sim.batch.inputs import Capture
from real2sim.batch.job import (JobSettings, build_capture, make_record, read_complete_scene,
                                skipped_record)
from real2sim.batch.records import RECORD_FIELDS, records_csv, summarise, write_batch_records


def _records():
    return [make_record("b", "failed", time_s=0.5, error="b/depth.png: bad", exit_code=3),
            make_record("a", "ok", objects=5, validation="passed", time_s=2.345,
                        peak_rss_mib=600.0),
            skipped_record("c", {"objects": [{}, {}], "validation": {"passed": False}})]


def test_csv_is_sorted_by_name_with_empty_cells_for_missing_values():
    rows = list(csv.reader(records_csv(_records()).splitlines()))
    assert rows[0] == list(RECORD_FIELDS)
    assert [r[0] for r in rows[1:]] == ["a", "b", "c"]
    assert rows[1] == ["a", "ok", "5", "passed", "2.35", "", "0", "600.0"]
    assert rows[2] == ["b", "failed", "", "", "0.5", "b/depth.png: bad", "3", ""]
    assert rows[3] == ["c", "skipped", "2", "failed", "0.0", "", "0", ""]


def test_batch_files_are_deterministic(tmp_path):
    records = _records()
    summary = summarise(records, total=4, wall_s=10.0, interrupted=False, backend="ray",
                        workers=2)
    assert summary == {"total": 4, "ok": 1, "failed": 1, "skipped": 1, "not_run": 1,
                       "interrupted": False, "backend": "ray", "workers": 2,
                       "wall_s": 10.0, "captures_per_minute": 12.0}
    write_batch_records(tmp_path, records, summary)
    first = {n: (tmp_path / n).read_bytes() for n in ("batch.json", "batch.csv")}
    write_batch_records(tmp_path, list(reversed(records)), summary)
    assert {n: (tmp_path / n).read_bytes() for n in first} == first
    document = json.loads(first["batch.json"])
    assert (document["format"], document["version"]) == ("real2sim-batch", 1)
    assert [c["name"] for c in document["captures"]] == ["a", "b", "c"]
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_only_a_scene_with_readable_scene_json_and_xml_is_complete(tmp_path):
    scene = tmp_path / "s"
    assert read_complete_scene(scene) is None
    scene.mkdir()
    (scene / "scene.json").write_text('{"objects": [')  # cut off
    assert read_complete_scene(scene) is None
    (scene / "scene.json").write_text('{"objects": [], "validation": {"passed": true}}')
    assert read_complete_scene(scene) is None  # no scene.xml
    (scene / "scene.xml").write_text("<mujoco/>")
    assert read_complete_scene(scene) == {"objects": [], "validation": {"passed": True}}


def test_a_corrupt_capture_gives_a_failed_record_with_builds_exit_code(
        tmp_path, make_capture, small_cfg):
    folder = make_capture(tmp_path / "in" / "bad", corrupt=True)
    capture = Capture("bad", str(folder / "color.png"), str(folder / "depth.png"),
                      str(folder / "camera.json"))
    record = build_capture(capture, str(tmp_path / "out"), small_cfg,
                           JobSettings(cache_dir=str(tmp_path / "cache")))
    assert (record["name"], record["status"], record["exit_code"]) == ("bad", "failed", 3)
    assert "depth.png" in record["error"] and "\n" not in record["error"]
    assert (record["objects"], record["validation"]) == (None, None)
    assert not (tmp_path / "out" / "bad").exists()


def test_a_bug_is_recorded_as_an_internal_error(tmp_path, make_capture, small_cfg,
                                                monkeypatch):
    import real2sim.pipeline

    def broken(*args, **kwargs):
        raise ValueError("boom\nsecond line")

    monkeypatch.setattr(real2sim.pipeline, "build_scene", broken)
    folder = make_capture(tmp_path / "in" / "a")
    capture = Capture("a", str(folder / "color.png"), str(folder / "depth.png"))
    record = build_capture(capture, str(tmp_path / "out"), small_cfg,
                           JobSettings(cache_dir=str(tmp_path / "cache")))
    assert record["exit_code"] == 1
    assert record["error"] == "internal error (ValueError: boom; second line)"


def test_an_interruption_is_not_swallowed(tmp_path, make_capture, small_cfg, monkeypatch):
    import real2sim.pipeline

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(real2sim.pipeline, "build_scene", interrupted)
    folder = make_capture(tmp_path / "in" / "a")
    with pytest.raises(KeyboardInterrupt):
        build_capture(Capture("a", str(folder / "color.png"), str(folder / "depth.png")),
                      str(tmp_path / "out"), small_cfg, JobSettings(cache_dir=str(tmp_path)))
