"""Training checkpoints: the file format of model/weights.py with a TrainConfig as "config".

The format (keys, atomic write, weights-only read) lives in real2sim.model.weights so the
inference backend loads weights without importing train/.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import torch

from real2sim.errors import ModelError
from real2sim.model.dreamup3d import DreamUp3D
from real2sim.model.weights import (build_model, parse_checkpoint_config, read_checkpoint,
                                    save_weights)
from real2sim.train.config import TrainConfig, train_config_from_json, train_config_to_json

CHECKPOINT_NAME = "checkpoint.pt"
load_checkpoint = read_checkpoint  # the training side's name for the one reader


def save_checkpoint(path: str | Path, model: torch.nn.Module,
                    optimizer: torch.optim.Optimizer | None, step: int,
                    cfg: TrainConfig) -> Path:
    """Atomically write a checkpoint; optimizer None writes an inference-only file."""
    return save_weights(path, model, step, train_config_to_json(cfg),
                        optimizer.state_dict() if optimizer else None)


def resume_weights(path: str | Path, model: torch.nn.Module, model_cfg: Any,
                   parse_config: Callable[[str], Any], device: torch.device
                   ) -> tuple[int, dict]:
    """Load a run's checkpoint into `model` for resuming: (step, the stored optimizer state,
    {} when the file has none). parse_config reads the checkpoint's config JSON; its .model
    must equal model_cfg, else ModelError (the weights would not fit)."""
    data = read_checkpoint(path, map_location=device)
    if parse_checkpoint_config(data, path, parse_config).model != model_cfg:
        raise ModelError(f"{path}: checkpoint was trained with another model config; use a "
                         "new --out or --no-resume to start over")
    model.load_state_dict(data["state_dict"])
    return int(data["step"]), data.get("optimizer") or {}


def load_model(path: str | Path, device: str | torch.device = "cpu"
               ) -> tuple[DreamUp3D, TrainConfig, int]:
    """(model in eval mode on device, its TrainConfig, its step) from a checkpoint."""
    data = read_checkpoint(path)
    cfg = parse_checkpoint_config(data, path, train_config_from_json)
    return build_model(data, path, cfg.model, device), cfg, int(data["step"])


def export_checkpoint(src: str | Path, dst: str | Path) -> Path:
    """Copy a training checkpoint without the optimizer state (the shipped asset)."""
    model, cfg, step = load_model(src)
    return save_checkpoint(dst, model, None, step, cfg)
