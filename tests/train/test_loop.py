import dataclasses
import json
from pathlib import Path

import pytest
import torch

from real2sim.errors import ConfigError, ModelError
from real2sim.train.checkpoint import load_checkpoint
from real2sim.train.config import load_train_config
from real2sim.train.loop import batch_indices, train
from real2sim.train.segmentation import load_seg_train_config

REPO = Path(__file__).resolve().parents[2]


def test_training_logs_every_term_and_writes_a_checkpoint(tiny_data, tiny_cfg, tmp_path):
    records = []
    path = train(tiny_data, tiny_cfg, tmp_path / "run", progress=records.append)
    steps = [r for r in records if "step" in r]
    assert [r["step"] for r in steps] == list(range(1, 7))
    for key in ("obs", "empty", "shape", "att", "sparsity", "mask", "total"):
        assert key in steps[-1]
    lines = (tmp_path / "run" / "log.jsonl").read_text().splitlines()
    assert len(lines) == 6 and json.loads(lines[-1])["step"] == 6
    assert load_checkpoint(path)["step"] == 6


def test_resume_continues_to_the_same_weights(tiny_data, tiny_cfg, tmp_path):
    straight = train(tiny_data, tiny_cfg, tmp_path / "a")
    train(tiny_data, dataclasses.replace(tiny_cfg, steps=3), tmp_path / "b")
    assert load_checkpoint(tmp_path / "b" / "checkpoint.pt")["step"] == 3
    resumed = train(tiny_data, tiny_cfg, tmp_path / "b", resume=True)
    a, b = load_checkpoint(straight)["state_dict"], load_checkpoint(resumed)["state_dict"]
    assert load_checkpoint(resumed)["step"] == 6
    for key in a:
        assert torch.allclose(a[key], b[key], atol=1e-5), key


def test_resume_refuses_another_architecture(tiny_data, tiny_cfg, tmp_path):
    train(tiny_data, dataclasses.replace(tiny_cfg, steps=1), tmp_path / "r")
    other = dataclasses.replace(tiny_cfg, model=dataclasses.replace(tiny_cfg.model,
                                                                    latent_dim=6))
    with pytest.raises(ModelError, match="another model config"):
        train(tiny_data, other, tmp_path / "r")


def test_batches_cover_every_sample_once_per_epoch():
    seen = [i for s in range(5) for i in batch_indices(s, 2, 10, seed=0)]
    assert sorted(seen) == list(range(10))


@pytest.mark.parametrize("loader", [load_train_config, load_seg_train_config])
@pytest.mark.parametrize("line, fragment", [("steps = 0", "steps = 0; must be >= 1"),
                                            ("lr = -1.0", "lr = -1.0; must be > 0"),
                                            ("batch_size = 0", "batch_size = 0")])
def test_a_step_setting_out_of_range_is_refused_when_loaded(tmp_path, loader, line, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(line + "\n")
    with pytest.raises(ConfigError, match=fragment):
        loader(path)


def test_shipped_configs_load(tmp_path):
    small = load_train_config(REPO / "configs" / "small_cpu.toml")
    full = load_train_config(REPO / "configs" / "full_gpu.toml")
    assert small.model.num_points == 2048 and small.model.triplane_res == 32
    assert full.model.num_points > small.model.num_points
    bad = tmp_path / "bad.toml"
    bad.write_text("stepz = 3\n")
    with pytest.raises(ConfigError, match="stepz"):
        load_train_config(bad)
