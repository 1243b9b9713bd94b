"""Labels, cache and training loop of the completion net (train/completion_*.py), tiny sizes."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
import trimesh
from tiny_dataset import write_tiny_dataset

from real2sim.errors import ConfigError, DataError
from real2sim.model.completion import CompletionNet
from real2sim.model.completion_config import tiny_completion_config
from real2sim.model.completion_torch import load_completion_model
from real2sim.train.completion_data import LabelConfig, build_completion_cache, label_queries
from real2sim.train.completion_loop import (CompletionTrainConfig, collate, config_task,
                                            init_weights, load_completion_config, split_samples,
                                            train_completion)
from real2sim.train.distributed import launch_training
from real2sim.types import OrientedBox


@pytest.fixture(scope="module")
def object_data(tmp_path_factory):
    return write_tiny_dataset(tmp_path_factory.mktemp("completion") / "data", n_scenes=2,
                              n_views=2, width=160, height=120)


def tiny_train_cfg(**overrides) -> CompletionTrainConfig:
    values = dict(model=tiny_completion_config(), steps=120, batch_size=8, queries=256,
                  lr=1e-2, val_fraction=0.0, val_every=1000, checkpoint_every=60,
                  log_every=1, labels=LabelConfig(uniform_queries=512, surface_queries=512,
                                                  surface_noise=0.05))
    values.update(overrides)
    return CompletionTrainConfig(**values)


def test_labels_of_a_cube_are_right_inside_and_outside():
    mesh = trimesh.creation.box(extents=[0.1, 0.1, 0.1])  # |x|, |y|, |z| <= 0.05
    box = OrientedBox(center=np.zeros(3), rotation=np.eye(3), extents=np.full(3, 0.1))
    cfg = tiny_completion_config()
    queries, inside = label_queries(mesh, box, cfg, LabelConfig(512, 512),
                                    np.random.default_rng(0))
    table = queries.astype(np.float64) * (0.1 * cfg.box_margin / 2)  # canonical -> metres
    margin = np.abs(np.abs(table).max(1) - 0.05)
    clear = margin > 1e-4  # float16 rounding near the faces
    assert clear.sum() > 900
    assert np.array_equal(inside[clear], (np.abs(table).max(1) < 0.05)[clear])
    assert 0.2 < inside[512:].mean() < 0.8  # near-surface queries straddle the surface


def test_cache_holds_the_visible_objects_with_consistent_labels(object_data, tmp_path):
    cfg = tiny_train_cfg()
    samples = build_completion_cache(object_data, cfg.model, cfg.perception, cfg.labels,
                                     tmp_path / "cache")
    assert 4 <= len(samples) <= 8  # 2 scenes x 2 views x 2 boxes, minus hidden ones
    assert samples.carved.shape[1] == cfg.model.carve_res ** 3
    for labels in samples.labels:  # a box fills part of its cube, never all of it
        assert 0.0 < labels[:512].mean() < 0.6
    again = build_completion_cache(object_data, cfg.model, cfg.perception, cfg.labels,
                                   tmp_path / "cache")
    assert np.array_equal(again.labels, samples.labels)
    train, val = split_samples(samples, 0.5)
    assert len(train) + len(val) == len(samples) and set(val.scene) == {1}
    # settings the samples do not depend on leave the cache valid; the carving's do not
    other = dataclasses.replace(cfg.perception, plane_iterations=7)
    build_completion_cache(object_data, cfg.model, other, cfg.labels, tmp_path / "cache")
    coarser = dataclasses.replace(cfg.perception, completion_voxel_m=0.006)
    with pytest.raises(DataError, match="cache was built"):
        build_completion_cache(object_data, cfg.model, coarser, cfg.labels, tmp_path / "cache")


def test_segmentation_samples_hold_the_builds_pixels_labelled_by_the_matched_mesh(
        object_data, tmp_path):
    cfg = tiny_train_cfg()
    truth = build_completion_cache(object_data, cfg.model, cfg.perception, cfg.labels,
                                   tmp_path / "truth")
    labels = dataclasses.replace(cfg.labels, pixels="segmentation")
    seg = build_completion_cache(object_data, cfg.model, cfg.perception, labels,
                                 tmp_path / "seg")
    assert 0 < len(seg) <= len(truth)
    # labelled by the matched true mesh in the fitted table frame the points are in (without
    # the frame change the mesh lies off the cube): near-surface queries straddle it, and a
    # box fills part of its cube
    for sample_labels in seg.labels:
        assert 0.0 < sample_labels[:512].mean() < 0.6
        assert 0.2 < sample_labels[512:].mean() < 0.8
    parallel = build_completion_cache(object_data, cfg.model, cfg.perception, labels,
                                      tmp_path / "seg2", workers=2)
    assert np.array_equal(parallel.labels, seg.labels)
    assert np.array_equal(parallel.points, seg.points)
    with pytest.raises(ConfigError, match="labels.pixels"):
        build_completion_cache(object_data, cfg.model, cfg.perception,
                               dataclasses.replace(cfg.labels, pixels="masks"), tmp_path / "x")


def test_a_config_with_an_unknown_pixel_source_is_refused_when_loaded(tmp_path):
    good = tmp_path / "seg.toml"
    good.write_text('task = "completion"\ncache_workers = 2\n[labels]\npixels = "segmentation"\n')
    assert load_completion_config(good).labels.pixels == "segmentation"
    bad = tmp_path / "bad.toml"
    bad.write_text('task = "completion"\n[labels]\npixels = "masks"\n')
    with pytest.raises(ConfigError, match="labels.pixels = 'masks'"):
        load_completion_config(bad)
    workers = tmp_path / "workers.toml"
    workers.write_text('task = "completion"\ncache_workers = 0\n')
    with pytest.raises(ConfigError, match="cache_workers"):
        load_completion_config(workers)


@pytest.mark.parametrize("line, fragment", [
    ("steps = 0", "steps = 0; must be >= 1"), ("lr = -0.001", "lr = -0.001; must be > 0"),
    ("batch_size = 0", "batch_size = 0"), ("val_fraction = 1.0", "val_fraction = 1.0"),
    ("queries = 8192", "labels.uniform_queries = 2048"), ("time_budget_s = -5.0", "time_budget_s"),
])
def test_a_step_setting_out_of_range_is_refused_when_loaded(tmp_path, line, fragment):
    """These were taken, and the sample cache (minutes) was built before anything failed."""
    path = tmp_path / "bad.toml"
    path.write_text(f'task = "completion"\n{line}\n')
    with pytest.raises(ConfigError, match=fragment):
        load_completion_config(path)


def test_training_halves_the_occupancy_loss_and_raises_volume_iou(object_data, tmp_path):
    cfg = tiny_train_cfg()
    records = []
    train_completion(object_data, cfg, tmp_path / "run", progress=records.append)
    steps = [r for r in records if "step" in r]
    first = np.mean([r["occ_object"] for r in steps[:5]])
    last = np.mean([r["occ_object"] for r in steps[-5:]])
    assert last < 0.5 * first
    first_s = np.mean([r["occ_shape"] for r in steps[:5]])
    last_s = np.mean([r["occ_shape"] for r in steps[-5:]])
    assert last_s < 0.5 * first_s
    iou_first = np.mean([r["iou"] for r in steps[:5]])
    iou_last = np.mean([r["iou"] for r in steps[-5:]])
    assert iou_last > iou_first + 0.1
    assert np.mean([r["shape"] for r in steps[-5:]]) < 0.1  # the distillation stays tight
    log = [json.loads(line) for line in (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    assert log[-1]["step"] == cfg.steps


def test_resume_continues_and_validation_sets_the_iso_level(object_data, tmp_path):
    cfg = tiny_train_cfg(steps=4, checkpoint_every=2, val_fraction=0.5, val_every=4)
    records = []
    ckpt = train_completion(object_data, cfg, tmp_path / "run", progress=records.append)
    data = torch.load(ckpt, weights_only=True)
    assert data["step"] == 4 and data["optimizer"]["adamw"]
    val = [r for r in records if "val_iou" in r][-1]
    assert float(data["state_dict"]["iso_level"]) == pytest.approx(val["val_iso"])
    more = tiny_train_cfg(steps=6, checkpoint_every=2, val_fraction=0.5, val_every=4)
    records = []
    train_completion(object_data, more, tmp_path / "run", progress=records.append)
    assert [r["step"] for r in records if "step" in r] == [5, 6]


def test_collate_shapes_and_the_config_task(object_data, tmp_path):
    cfg = tiny_train_cfg()
    samples = build_completion_cache(object_data, cfg.model, cfg.perception, cfg.labels,
                                     tmp_path / "cache")
    batch = collate(samples, [0, 1], cfg, np.random.default_rng(0), torch.device("cpu"))
    assert batch.points_table.shape == (2, cfg.model.input_points, 3)
    assert batch.queries.shape == (2, cfg.queries, 3) and batch.labels.shape == (2, cfg.queries)
    assert int(batch.uniform.sum()) == cfg.queries
    assert config_task("configs/completion_cpu.toml") == "completion"
    assert config_task("configs/small_cpu.toml") == ""


def test_a_warm_start_adds_the_volume_branch_and_answers_as_before(object_data, tmp_path):
    base = tiny_train_cfg(steps=2, checkpoint_every=2)
    ckpt = train_completion(object_data, base, tmp_path / "base")
    grown = tiny_train_cfg(steps=0, init_from=str(ckpt),
                           model=tiny_completion_config(volume_channels=4))
    samples = build_completion_cache(object_data, base.model, base.perception, base.labels,
                                     tmp_path / "cache")
    batch = collate(samples, [0, 1], base, np.random.default_rng(0), torch.device("cpu"))
    old = load_completion_model(ckpt)
    new = CompletionNet(grown.model).eval()
    init_weights(ckpt, new, grown, torch.device("cpu"))
    assert new.shape_graf.carve_volume is not None
    with torch.no_grad():
        a, b = old(batch.inputs()), new(batch.inputs())
        assert torch.allclose(old.object_occupancy(a, batch.queries),
                              new.object_occupancy(b, batch.queries), atol=1e-6)
    from real2sim.model.completion_torch import export_completion_weights
    exported = export_completion_weights(ckpt, tmp_path / "base.npz")  # what assets/ ships
    from_npz = CompletionNet(grown.model).eval()
    init_weights(exported, from_npz, grown, torch.device("cpu"))
    with torch.no_grad():
        assert torch.allclose(new.object_occupancy(b, batch.queries),
                              from_npz.object_occupancy(from_npz(batch.inputs()), batch.queries))
    wider = tiny_train_cfg(init_from=str(ckpt),
                           model=tiny_completion_config(volume_channels=4, latent_dim=12))
    with pytest.raises(ConfigError, match="more than volume_channels"):
        init_weights(ckpt, CompletionNet(wider.model), wider, torch.device("cpu"))


@pytest.mark.slow  # spawns two ranks: ~10-20 s on a 2-core CPU
def test_two_gloo_processes_train_the_completion_net_like_one(object_data, tmp_path):
    # tolerance: train/test_distributed.py's docstring (summation order of the gradient)
    cfg = tiny_train_cfg(steps=3, batch_size=4, checkpoint_every=3, val_fraction=0.5,
                         val_every=3)
    one = torch.load(train_completion(object_data, cfg, tmp_path / "one"), weights_only=True)
    two = torch.load(launch_training(train_completion, object_data, cfg, tmp_path / "two",
                                     resume=True, progress=None, devices=2), weights_only=True)
    assert two["step"] == 3
    assert two["optimizer"]["best_val_iou"] == pytest.approx(one["optimizer"]["best_val_iou"],
                                                             abs=1e-4)
    for key, value in one["state_dict"].items():
        assert torch.allclose(two["state_dict"][key], value, atol=1e-5), key
