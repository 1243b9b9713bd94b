"""Checkpoints: {"state_dict", "optimizer", "step", "config" (TrainConfig JSON)}.

Written with torch.save to a temporary file in the same folder and moved into place with
os.replace, so a crash never leaves a half-written checkpoint under the final name; read with
torch.load(weights_only=True) (no pickled code runs on load).
"""
from __future__ import annotations

import os
from pathlib import Path

import torch

from real2sim.errors import ConfigError, ModelError
from real2sim.model.dreamup3d import DreamUp3D
from real2sim.train.config import TrainConfig, train_config_from_json, train_config_to_json

CHECKPOINT_NAME = "checkpoint.pt"


def save_checkpoint(path: str | Path, model: torch.nn.Module,
                    optimizer: torch.optim.Optimizer | None, step: int,
                    cfg: TrainConfig) -> Path:
    """Atomically write a checkpoint; optimizer None writes an inference-only file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    data = {"state_dict": state, "optimizer": optimizer.state_dict() if optimizer else {},
            "step": int(step), "config": train_config_to_json(cfg)}
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(data, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict:
    """Read a checkpoint dict; ModelError when missing, corrupt or of the wrong layout."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: checkpoint not found; train one with `python -m "
                         "real2sim.train.run` or set model.checkpoint to an existing file")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises many types for truncated or foreign files
        raise ModelError(f"{path}: cannot read checkpoint ({type(exc).__name__}: {exc}); "
                         "the file is corrupt or not a DreamUp3D checkpoint, retrain or "
                         "re-copy it") from None
    missing = [k for k in ("state_dict", "step", "config") if k not in data]
    if not isinstance(data, dict) or missing:
        raise ModelError(f"{path}: checkpoint lacks {missing}; expected keys state_dict, "
                         "optimizer, step, config (a file written by real2sim.train)")
    return data


def load_model(path: str | Path, device: str | torch.device = "cpu"
               ) -> tuple[DreamUp3D, TrainConfig, int]:
    """(model in eval mode on device, its TrainConfig, its step) from a checkpoint."""
    data = load_checkpoint(path)
    try:
        cfg = train_config_from_json(data["config"])
    except (ConfigError, ValueError, TypeError) as exc:
        raise ModelError(f"{path}: checkpoint config does not match this version of "
                         f"real2sim ({exc}); retrain the model") from None
    model = DreamUp3D(cfg.model)
    try:
        model.load_state_dict(data["state_dict"])
    except RuntimeError as exc:
        raise ModelError(f"{path}: weights do not match the stored config ({exc}); the file "
                         "was edited or written by another version, retrain") from None
    return model.to(device).eval(), cfg, int(data["step"])


def export_checkpoint(src: str | Path, dst: str | Path) -> Path:
    """Copy a training checkpoint without the optimizer state (the shipped asset)."""
    model, cfg, step = load_model(src)
    return save_checkpoint(dst, model, None, step, cfg)
