"""The completion net on torch: reading training checkpoints, the torch runner (CUDA, nets
with the 3D carving branch), and the export of a checkpoint to the .npz the NumPy runtime
reads (`real2sim export-completion`)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from real2sim.errors import ModelError
from real2sim.model.completion import CompletionInputs, CompletionNet, cube_boxes
from real2sim.model.completion_io import (LearnedShape, cube_grid, grid_cells, object_arrays,
                                          parse_completion_config, read_npz_weights)
from real2sim.model.completion_config import CompletionConfig
from real2sim.model.compose import make_voxel_centres
from real2sim.model.triplane import occupancy_from_sigma
from real2sim.model.weights import read_checkpoint
from real2sim.types import ObjectEstimate, OrientedBox


def read_torch_weights(path: str | Path) -> tuple[CompletionConfig, dict, int]:
    """(config, state dict as float32 NumPy arrays, step) of a training checkpoint."""
    data = read_checkpoint(path)
    cfg = parse_completion_config(data["config"], path)
    state = {k: v.detach().cpu().numpy() for k, v in data["state_dict"].items()}
    return cfg, state, int(data["step"])


def net_from_state(cfg: CompletionConfig, state: dict, path: str | Path,
                   device: str | torch.device = "cpu") -> CompletionNet:
    """CompletionNet in eval mode on device with the given weights."""
    model = CompletionNet(cfg)
    try:
        model.load_state_dict({k: torch.from_numpy(np.asarray(v)) for k, v in state.items()})
    except RuntimeError as exc:
        raise ModelError(f"{path}: weights do not match the stored config ({exc}); retrain")
    return model.to(device).eval()


def load_completion_model(path: str | Path, device: str | torch.device = "cpu"
                          ) -> CompletionNet:
    """CompletionNet in eval mode from a checkpoint (.pt) or an export (.npz)."""
    path = Path(path)  # the backend's read_completion_weights would import this module
    read = read_npz_weights if path.suffix == ".npz" else read_torch_weights
    cfg, state, _ = read(path)
    return net_from_state(cfg, state, path, device)


def export_completion_weights(src: str | Path, dst: str | Path) -> Path:
    """Write the weights of a completion checkpoint as the .npz the NumPy runtime reads (its
    arrays, config JSON and step; no optimiser state, no pickles), atomically."""
    data = read_checkpoint(src)
    parse_completion_config(data["config"], src)  # refuse a scene checkpoint here
    dst = Path(dst)
    if dst.suffix != ".npz":
        raise ModelError(f"{dst}: the export must be a .npz file")
    dst.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: v.detach().cpu().numpy() for k, v in data["state_dict"].items()}
    tmp = dst.with_name(f".{dst.stem}.tmp.npz")
    np.savez(tmp, __config__=np.array(data["config"]), __step__=np.array(int(data["step"])),
             **arrays)
    os.replace(tmp, dst)
    return dst


class TorchRunner:
    """completion_backend.CompletionRunner on the torch CompletionNet."""

    def __init__(self, model: CompletionNet, device: torch.device):
        self.cfg, self.model, self.device = model.cfg, model, device

    @classmethod
    def from_state(cls, cfg: CompletionConfig, state: dict, device: str, path: str | Path
                   ) -> "TorchRunner":
        use_cuda = device == "cuda" or (device == "auto" and torch.cuda.is_available())
        dev = torch.device("cuda" if use_cuda else "cpu")
        return cls(net_from_state(cfg, state, path, dev), dev)

    def inputs(self, objects: list[ObjectEstimate], seed: int) -> CompletionInputs:
        pts, cols, centers, rotations, extents, carved = (
            torch.as_tensor(a, device=self.device) for a in object_arrays(objects, self.cfg, seed))
        return CompletionInputs(pts, cols, cube_boxes(centers, rotations, extents, self.cfg),
                                carved)

    def learned_shapes(self, objects: list[ObjectEstimate], seed: int, voxel_m: float
                       ) -> list[LearnedShape]:
        with torch.no_grad():
            out = self.model(self.inputs(objects, seed))
        boxes, shapes = out.object_boxes, []
        for i in range(len(objects)):
            size = float(boxes.size[i, 0])
            g = grid_cells(size, voxel_m)
            pts = make_voxel_centres(g, self.device)[None]  # (1, g^3, 3)
            with torch.no_grad():
                sigma = self.model.object_graf.query(out.object_planes[i:i + 1],
                                                     out.carved_object[i:i + 1], pts)
            phi = occupancy_from_sigma(sigma).view(g, g, g).cpu().numpy()
            box = OrientedBox(center=boxes.center[i, 0].cpu().numpy().astype(float),
                              rotation=boxes.rotation[i, 0].cpu().numpy().astype(float),
                              extents=boxes.extents[i, 0].cpu().numpy().astype(float))
            shapes.append(LearnedShape(box, cube_grid(phi, size, float(self.model.iso_level)),
                                       out.z_mu[i].cpu().numpy()))
        return shapes
