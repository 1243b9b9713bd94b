"""Checkpoint files: {"state_dict", "optimizer", "step", "config"}, read and written here only.

"config" is the training config as JSON text (train.config.TrainConfig); its "model" table is
the DreamUp3DConfig that rebuilds the network, so inference needs nothing from train/.
Written with torch.save to a temporary file in the same folder and moved into place with
os.replace, so a crash never leaves a half-written checkpoint under the final name; read with
torch.load(weights_only=True) (no pickled code runs on load).
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable, TypeVar

import torch

from real2sim.config import config_from_dict
from real2sim.errors import ConfigError, ModelError
from real2sim.model.config import DreamUp3DConfig
from real2sim.model.dreamup3d import DreamUp3D

T = TypeVar("T")


def save_weights(path: str | Path, model: torch.nn.Module, step: int, config_json: str,
                 optimizer_state: dict | None = None) -> Path:
    """Atomically write a checkpoint; optimizer_state None writes an inference-only file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    data = {"state_dict": state, "optimizer": optimizer_state or {}, "step": int(step),
            "config": config_json}
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(data, tmp)
    os.replace(tmp, path)
    return path


def read_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict:
    """Read a checkpoint dict; ModelError when missing, corrupt or of the wrong layout."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: checkpoint not found; train one with `real2sim train` "
                         "or set model.checkpoint to an existing file")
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


def parse_checkpoint_config(data: dict, path: str | Path, parse: Callable[[str], T]) -> T:
    """parse(the checkpoint's config JSON text); ModelError when it does not fit this version."""
    try:
        return parse(data["config"])
    except (ConfigError, ValueError, TypeError, AttributeError) as exc:
        raise ModelError(f"{path}: checkpoint config does not match this version of "
                         f"real2sim ({exc}); retrain the model") from None


def build_model(data: dict, path: str | Path, cfg: DreamUp3DConfig,
                device: str | torch.device = "cpu") -> DreamUp3D:
    """The network of `cfg` with the checkpoint's weights, in eval mode on device."""
    model = DreamUp3D(cfg)
    try:
        model.load_state_dict(data["state_dict"])
    except RuntimeError as exc:
        raise ModelError(f"{path}: weights do not match the stored config ({exc}); the file "
                         "was edited or written by another version, retrain") from None
    return model.to(device).eval()


def load_model(path: str | Path, device: str | torch.device = "cpu") -> tuple[DreamUp3D, int]:
    """(model in eval mode on device, its step) from a checkpoint."""
    data = read_checkpoint(path)
    cfg = parse_checkpoint_config(data, path, lambda text: config_from_dict(
        DreamUp3DConfig, json.loads(text).get("model", {}), where="checkpoint config.model"))
    return build_model(data, path, cfg, device), int(data["step"])
