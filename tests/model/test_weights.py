"""The checkpoint format of model/weights.py: inference loads a network without train/."""
from __future__ import annotations

import json

import pytest
import torch

from real2sim.errors import ModelError
from real2sim.model.config import tiny_model_config
from real2sim.model.dreamup3d import DreamUp3D
from real2sim.model.weights import load_model, read_checkpoint, save_weights


def test_weights_round_trip_with_only_the_model_table(tmp_path):
    cfg = tiny_model_config()
    torch.manual_seed(0)
    model = DreamUp3D(cfg)
    config = {"model": json.loads(json.dumps(cfg.__dict__)), "steps": 5}
    path = save_weights(tmp_path / "w.pt", model, 5, json.dumps(config))
    loaded, step = load_model(path)
    assert step == 5 and loaded.cfg == cfg and not loaded.training
    for key, value in model.state_dict().items():
        assert torch.equal(loaded.state_dict()[key], value)
    assert read_checkpoint(path)["optimizer"] == {}


def test_a_config_of_another_version_names_the_key(tmp_path):
    model = DreamUp3D(tiny_model_config())
    path = save_weights(tmp_path / "w.pt", model, 1, json.dumps({"model": {"num_pointz": 3}}))
    with pytest.raises(ModelError, match="num_pointz.*retrain"):
        load_model(path)
