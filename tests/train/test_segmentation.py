"""train/segmentation.py: the cache of a synth data set, augmentation, a resumable run."""
import json

import torch

from real2sim.model.seghead import tiny_seghead_config
from real2sim.train.segmentation import (SegTrainConfig, augment, build_seg_cache,
                                         train_segmentation)


def test_cache_and_augment(tiny_data, tmp_path):
    cfg = SegTrainConfig(model=tiny_seghead_config(), cache_points=200)
    samples = build_seg_cache(tiny_data, cfg, tmp_path / "cache.pt")
    assert samples and set(samples[0]) == {"points", "normals", "colors", "labels"}
    assert int(samples[0]["labels"].max()) >= 1  # object points with their mask labels
    assert float(samples[0]["points"][:, 2].min()) > 0.0  # above the table only
    out = augment(samples[0], 64, torch.Generator().manual_seed(0))
    assert out["points"].shape == (64, 3) and out["colors"].max() <= 1.0
    assert torch.allclose(out["normals"].norm(dim=1), torch.ones(64), atol=1e-5)


def test_training_resumes_from_last_checkpoint(tiny_data, tmp_path):
    cfg = SegTrainConfig(model=tiny_seghead_config(), steps=3, batch_size=1,
                         checkpoint_every=2, log_every=1, cache_points=200)
    path = train_segmentation(tiny_data, cfg, tmp_path)
    assert torch.load(path, weights_only=True)["step"] == 3
    more = SegTrainConfig(**{**cfg.__dict__, "steps": 5})
    train_segmentation(tiny_data, more, tmp_path)
    data = torch.load(path, weights_only=True)
    assert data["step"] == 5 and json.loads(data["config"])["model"]["embedding_dim"] == 4
    assert len((tmp_path / "log.jsonl").read_text().splitlines()) == 5


def test_export_drops_the_optimiser(tiny_data, tmp_path):
    from real2sim.model.segment_learned import load_segmentation_head
    from real2sim.train.segmentation import export_segmentation
    cfg = SegTrainConfig(model=tiny_seghead_config(), steps=1, batch_size=1, cache_points=200)
    path = export_segmentation(train_segmentation(tiny_data, cfg, tmp_path),
                               tmp_path / "asset.pt")
    assert torch.load(path, weights_only=True)["optimizer"] == {}
    assert load_segmentation_head(str(path)).cfg == cfg.model
