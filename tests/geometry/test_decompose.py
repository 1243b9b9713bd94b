import dataclasses
import os
import threading
from pathlib import Path

import numpy as np
import pytest
import trimesh

from real2sim.config import MeshConfig
from real2sim.errors import ConfigError, GeometryError
from real2sim.geometry import decompose
from real2sim.geometry.decompose import (cache_key, decompose_convex, decompose_many,
                                         resolve_cache_dir, to_valid_hull)
from real2sim.geometry.marching import extract_mesh
from real2sim.geometry.quality import measure_decomposition
from real2sim.geometry.repair import make_watertight


@pytest.fixture
def l_mesh(grids) -> trimesh.Trimesh:
    return make_watertight(extract_mesh(grids.l_shape(), MeshConfig()), MeshConfig())


def forbid_coacd(monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("CoACD must not run here")
    monkeypatch.setattr(decompose, "run_coacd", fail)


def test_l_shape_gives_several_convex_parts(l_mesh, dec_cfg):
    parts, flags = decompose_convex(l_mesh, dec_cfg)
    assert flags == []
    assert len(parts) >= 2
    for part in parts:
        assert part.is_convex and part.volume > 0
        assert 4 <= len(part.vertices) <= dec_cfg.max_ch_vertex
    quality = measure_decomposition(l_mesh, parts)
    assert quality["iou"] >= 0.85
    assert quality["volume_ratio"] < 1.2


def test_same_input_gives_identical_parts(l_mesh, dec_cfg, tmp_path):
    first, _ = decompose_convex(l_mesh, dec_cfg)
    other = dataclasses.replace(dec_cfg, cache_dir=str(tmp_path / "second"))
    second, _ = decompose_convex(l_mesh, other)
    assert len(first) == len(second)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.faces, b.faces)


def test_cache_hit_skips_coacd(l_mesh, dec_cfg, monkeypatch):
    fresh, _ = decompose_convex(l_mesh, dec_cfg)
    assert list(resolve_cache_dir(dec_cfg).glob("*.npz"))
    forbid_coacd(monkeypatch)
    cached, flags = decompose_convex(l_mesh, dec_cfg)
    assert flags == []
    for a, b in zip(fresh, cached, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.faces, b.faces)


def test_cache_key_ignores_workers_but_not_coacd_arguments(l_mesh, dec_cfg):
    key = cache_key(l_mesh, dec_cfg)
    assert cache_key(l_mesh, dataclasses.replace(dec_cfg, workers=4, cache_dir="x")) == key
    assert cache_key(l_mesh, dataclasses.replace(dec_cfg, threshold=0.2)) != key


def test_cache_dir_follows_environment(monkeypatch, dec_cfg, tmp_path):
    no_dir = dataclasses.replace(dec_cfg, cache_dir="")
    monkeypatch.setenv("REAL2SIM_CACHE_DIR", str(tmp_path / "env"))
    assert resolve_cache_dir(no_dir) == tmp_path / "env"
    monkeypatch.delenv("REAL2SIM_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert resolve_cache_dir(no_dir) == tmp_path / "xdg" / "real2sim" / "coacd"


def test_coacd_failure_falls_back_to_hull(l_mesh, dec_cfg, monkeypatch):
    def crash(*args, **kwargs):
        raise RuntimeError("simulated CoACD crash")
    monkeypatch.setattr(decompose, "run_coacd", crash)
    parts, flags = decompose_convex(l_mesh, dec_cfg)
    assert flags == ["hull_fallback"]
    assert len(parts) == 1 and parts[0].is_convex
    # Capped to max_ch_vertex vertices, the hull loses a little of its volume.
    assert 0.97 * l_mesh.convex_hull.volume < parts[0].volume <= l_mesh.convex_hull.volume + 1e-12
    assert not list(resolve_cache_dir(dec_cfg).glob("*.npz"))  # fallbacks are not cached


def test_empty_coacd_output_falls_back_to_hull(l_mesh, dec_cfg, monkeypatch):
    flat = [(np.zeros((3, 3)), np.array([[0, 1, 2]]))]
    monkeypatch.setattr(decompose, "run_coacd", lambda *a, **k: flat)
    parts, flags = decompose_convex(l_mesh, dec_cfg)
    assert flags == ["hull_fallback"] and len(parts) == 1


def test_flat_mesh_raises(dec_cfg, monkeypatch):
    monkeypatch.setattr(decompose, "run_coacd", lambda *a, **k: [])
    flat = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2], [1, 3, 2]])
    with pytest.raises(GeometryError, match="object_07"):
        decompose_convex(flat, dec_cfg, name="object_07")


def test_hull_vertices_are_capped():
    points = np.random.default_rng(0).normal(size=(500, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    hull = to_valid_hull(points * 0.05, max_vertices=16)
    assert len(hull.vertices) <= 16 and hull.is_convex and hull.volume > 0


def test_bad_config_raises(l_mesh, dec_cfg):
    with pytest.raises(ConfigError, match="preprocess_mode"):
        decompose_convex(l_mesh, dataclasses.replace(dec_cfg, preprocess_mode="sometimes"))


def test_decompose_many_keeps_input_order(l_mesh, dec_cfg, monkeypatch):
    boxes = [trimesh.creation.box([0.02 * (i + 1), 0.03, 0.04]) for i in range(3)]
    # Served from the pool of spawned workers (CoACD really runs there).
    results = decompose_many(boxes, dataclasses.replace(dec_cfg, workers=2))
    assert len(results) == 3
    for box, (parts, flags) in zip(boxes, results):
        assert flags == []
        total = sum(p.volume for p in parts)
        assert total == pytest.approx(box.volume, rel=0.05)
    # Second call: all cache hits, CoACD never runs, same order.
    forbid_coacd(monkeypatch)
    again = decompose_many(boxes, dataclasses.replace(dec_cfg, workers=2))
    for (a, _), (b, _) in zip(results, again, strict=True):
        np.testing.assert_array_equal(np.vstack([p.vertices for p in a]),
                                      np.vstack([p.vertices for p in b]))


def test_pool_workers_run_coacd_without_trimesh_or_open3d(dec_cfg, tmp_path):
    # A worker imports numpy and coacd only: trimesh (scipy, networkx) and open3d would cost
    # each worker ~1 s of CPU next to the perception it overlaps (module docstring).
    # single_hull_fill 1.0: boxes would otherwise skip CoACD (and the pool) as their own hull
    cfg = dataclasses.replace(dec_cfg, workers=2, cache_dir=str(tmp_path / "cache"),
                              single_hull_fill=1.0)
    boxes = [trimesh.creation.box([0.02 * (i + 1), 0.03, 0.04]) for i in range(3)]
    assert [flags for _, flags in decompose_many(boxes, cfg)] == [[], [], []]
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 3  # stored by the caller
    pool = decompose._POOL[cfg.workers]
    # Each query holds its worker 0.2 s, so the 8 reach every worker, also the one that ran
    # the CoACD jobs (4 instant ones could all land on an idle other worker).
    query = ("(__import__('time').sleep(0.2), "
             "(__import__('os').getpid(), sorted(__import__('sys').modules)))[1]")
    answers = list(pool.map(eval, [query] * 8))
    assert {pid for pid, _ in answers} == set(pool._processes)  # every worker answered
    loaded = [modules for _, modules in answers]
    assert any("coacd" in modules for modules in loaded)
    assert [sorted({"trimesh", "scipy", "open3d"} & set(m)) for m in loaded] == [[]] * 8


def test_a_pool_whose_worker_died_between_builds_is_restarted(l_mesh, dec_cfg):
    import os
    import signal
    import time

    cfg = dataclasses.replace(dec_cfg, workers=2, single_hull_fill=1.0)  # the box uses CoACD
    pool = decompose.start_decomposition_pool(cfg)
    for future in [pool.submit(os.getpid) for _ in range(2)]:
        future.result()
    os.kill(next(iter(pool._processes)), signal.SIGKILL)  # as the OOM killer would
    deadline = time.monotonic() + 30
    while not pool._broken and time.monotonic() < deadline:
        time.sleep(0.05)
    assert pool._broken
    boxes = [trimesh.creation.box((0.05, 0.04, 0.03)), l_mesh]
    results = decompose_many(boxes, cfg)
    assert [flags for _, flags in results] == [[], []]  # decomposed, not hull fallbacks
    assert decompose._POOL[cfg.workers] is not pool
    decompose._discard_pool(cfg)


def test_a_nearly_convex_mesh_is_its_own_hull_without_coacd(l_mesh, dec_cfg, monkeypatch,
                                                           tmp_path):
    forbid_coacd(monkeypatch)
    cfg = dataclasses.replace(dec_cfg, cache_dir=str(tmp_path / "cache"))
    cylinder = trimesh.creation.cylinder(0.03, 0.1, sections=32)
    (parts, flags), = decompose_many([cylinder], cfg)
    assert flags == [] and len(parts) == 1
    assert parts[0].volume == pytest.approx(cylinder.convex_hull.volume, rel=1e-6)
    assert not list(Path(cfg.cache_dir).glob("*.npz"))  # nothing to cache
    # The L shape fills far less of its hull: CoACD is asked (here it fails, as forbidden,
    # so the part is the flagged hull fallback, not a silent single hull).
    assert l_mesh.volume < 0.9 * l_mesh.convex_hull.volume
    assert decompose_many([l_mesh], cfg)[0][1] == ["hull_fallback"]


def test_single_hull_fill_must_be_positive(dec_cfg):
    with pytest.raises(ConfigError, match="single_hull_fill"):
        decompose_many([trimesh.creation.box((0.1, 0.1, 0.1))],
                       dataclasses.replace(dec_cfg, single_hull_fill=0.0))


def test_a_batch_starts_each_job_when_it_is_added(l_mesh, dec_cfg, tmp_path):
    # The geometry stage meshes the next object while CoACD runs on this one: the job must
    # be in the pool from add(), not only once results() is asked for.
    import time
    cfg = dataclasses.replace(dec_cfg, workers=2, cache_dir=str(tmp_path / "cache"))
    batch = decompose.DecompositionBatch(cfg)
    batch.add(l_mesh, "object_00")
    future = batch._items[0][3]
    assert future is not None
    deadline = time.monotonic() + 60
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert future.done()  # finished without results() being called
    (parts, flags), = batch.results()
    assert flags == [] and len(parts) >= 2
    assert list((tmp_path / "cache").glob("*.npz"))  # the caller stored it


def test_a_cancelled_batch_leaves_the_pool_free_for_the_next_build(l_mesh, dec_cfg, tmp_path):
    cfg = dataclasses.replace(dec_cfg, workers=2, cache_dir=str(tmp_path / "cache"),
                              single_hull_fill=1.0)
    batch = decompose.DecompositionBatch(cfg)
    for i in range(6):
        batch.add(l_mesh.copy().apply_scale(1.0 + 0.1 * i), f"object_{i:02d}")
    batch.cancel()
    cancelled = sum(item[3].cancelled() for item in batch._items)
    assert cancelled >= 1  # the queued jobs are dropped (two may have started)
    boxes = [trimesh.creation.box((0.05, 0.04, 0.03))]
    assert [flags for _, flags in decompose_many(boxes, cfg)] == [[]]


def test_in_process_coacd_runs_on_threads_and_gives_the_parts_of_one_call(l_mesh, dec_cfg,
                                                                          monkeypatch, tmp_path):
    meshes = [l_mesh, l_mesh.copy().apply_scale(0.8),
              l_mesh.copy().apply_transform(trimesh.transformations.rotation_matrix(0.7, [0, 0, 1]))]
    cfg = dataclasses.replace(dec_cfg, workers=1, cache_dir=str(tmp_path / "cache"))
    alone = [decompose.decompose_uncached(m, cfg) for m in meshes]
    threads, real = [], decompose.run_coacd

    def recorded(*args, **kwargs):
        threads.append(threading.current_thread().name)
        return real(*args, **kwargs)
    monkeypatch.setattr(decompose, "run_coacd", recorded)
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    together = decompose_many(meshes, cfg)
    assert len(threads) == 3 and all(n.startswith("real2sim-coacd") for n in threads)
    for (a, fa), (b, fb) in zip(alone, together, strict=True):
        assert fa == fb == []
        assert len(a) == len(b)
        for pa, pb in zip(a, b, strict=True):
            np.testing.assert_array_equal(pa.vertices, pb.vertices)


def test_one_coacd_thread_where_omp_asks_for_one(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert decompose.in_process_threads() == 1
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert decompose.in_process_threads() == min(2, os.cpu_count() or 1)
