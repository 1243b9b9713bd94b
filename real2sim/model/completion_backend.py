"""The `dreamup3d_completion` backend: segmentation -> per-object learned completion -> refit.

perception.geometric (table plane, segmentation, boxes, carving: the per-object stage's
inputs) -> for every object its own observed points and its carving in the canonical cube ->
CompletionNet (model/completion.py): shape-GRAF, min-volume box refit, object-GRAF -> the
object's box becomes the refit box and its grid the object-GRAF occupancy on a 48-64^3 grid
over the refit cube, remapped so the iso level chosen on validation data (stored with the
weights) lands on 0.5. Objects whose learned grid holds no solid keep the carving (flag
`learned_shape_fallback`); the others are flagged `learned_completion`.

The forward pass runs in NumPy (model/completion_numpy.py, no torch import) or in torch
(model/completion_torch.py), model.completion_runtime: "auto" takes NumPy unless the net has
the 3D carving branch or model.device = "cuda". Weights come from a .npz (`real2sim
export-completion`, what `assets/` ships) or a training checkpoint .pt (read through torch).
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Protocol

import numpy as np

from real2sim.config import MeshConfig, ModelConfig, PerceptionConfig
from real2sim.errors import ConfigError
from real2sim.model.completion_config import CompletionConfig
from real2sim.model.completion_io import LearnedShape, read_npz_weights
from real2sim.types import (ObjectEstimate, OccupancyGrid, OrientedBox, PerceptionResult,
                            RGBDFrame, TablePlane)

MIN_SOLID_VOLUMES = 4  # a learned grid needs this many mesh.min_volume_m3 of solid to be meshed
LEARNED = "learned_completion"
FALLBACK = "learned_shape_fallback"
RUNTIMES = ("auto", "numpy", "torch")
_RUNNERS: dict[tuple, "CompletionRunner"] = {}


class CompletionRunner(Protocol):
    """A loaded completion net, NumPy or torch: learned_shapes(objects, seed, voxel_m)."""

    cfg: CompletionConfig

    def learned_shapes(self, objects: list[ObjectEstimate], seed: int, voxel_m: float
                       ) -> list[LearnedShape]: ...


def empty_seen_free(grid: OccupancyGrid, box: OrientedBox, table: TablePlane,
                    frame: RGBDFrame) -> OccupancyGrid:
    """The grid with every voxel the camera saw through set to 0: the net may complete what
    the photo hides, never what it shows empty (the carving's own rule, applied after)."""
    from real2sim.perception.completion import seen_free
    centers_table = grid.centers_box() @ box.rotation.T + box.center
    free = seen_free(centers_table, table, frame, grid.voxel_size).reshape(grid.occupancy.shape)
    return OccupancyGrid(np.where(free, 0.0, grid.occupancy).astype(np.float32),
                         grid.origin_box, grid.voxel_size)


def grid_is_usable(grid: OccupancyGrid, cfg: MeshConfig) -> bool:
    """Whether the learned occupancy holds a solid worth meshing; an under-trained GRAF can
    stay below phi_T everywhere, and the object must not be dropped for that (the caller
    falls back to the carving and flags it)."""
    solid_m3 = float((grid.occupancy > cfg.iso_level).sum()) * grid.voxel_size ** 3
    return solid_m3 >= MIN_SOLID_VOLUMES * cfg.min_volume_m3


def read_completion_weights(path: str | Path) -> tuple[CompletionConfig, dict, int]:
    """(config, state dict of float32 arrays, step) of a completion net: a .npz export or a
    training checkpoint (.pt, read through torch, imported only then)."""
    path = Path(path)
    if path.suffix == ".npz":
        return read_npz_weights(path)
    from real2sim.model.completion_torch import read_torch_weights
    return read_torch_weights(path)


def completion_runner(cfg: ModelConfig) -> CompletionRunner:
    """The completion net of cfg.completion_checkpoint on cfg.completion_runtime, loaded
    once per process (again when the file changes)."""
    from real2sim.config import resolve_checkpoint
    if cfg.completion_runtime not in RUNTIMES:
        raise ConfigError(f"model.completion_runtime = {cfg.completion_runtime!r}; valid: "
                          f"{', '.join(RUNTIMES)}")
    path = resolve_checkpoint(cfg.completion_checkpoint)
    key = (str(path), cfg.completion_runtime, cfg.device,
           path.stat().st_mtime_ns if path.is_file() else 0)
    if key not in _RUNNERS:
        net_cfg, state, _ = read_completion_weights(path)
        runtime = cfg.completion_runtime
        if runtime == "auto":
            runtime = "torch" if cfg.device == "cuda" else "numpy"
        if runtime == "numpy":
            from real2sim.model.completion_numpy import NumpyRunner
            _RUNNERS[key] = NumpyRunner(net_cfg, state)
        else:
            from real2sim.model.completion_torch import TorchRunner
            _RUNNERS[key] = TorchRunner.from_state(net_cfg, state, cfg.device, path)
    return _RUNNERS[key]


def complete_objects(objects: list[ObjectEstimate], runner: CompletionRunner,
                     cfg: PerceptionConfig, mesh_cfg: MeshConfig, seed: int = 0,
                     seen: tuple[TablePlane, RGBDFrame] | None = None) -> None:
    """Replace each object's box and grid by the learned ones, in place (module docstring).
    seen: (table, frame) to empty the voxels the camera saw through (empty_seen_free)."""
    if not objects:
        return
    for obj, shape in zip(objects, runner.learned_shapes(objects, seed,
                                                         cfg.completion_voxel_m)):
        grid = shape.grid
        if seen is not None:
            grid = empty_seen_free(grid, shape.box, *seen)
        if not grid_is_usable(grid, mesh_cfg):
            obj.flags = sorted(set(obj.flags) | {FALLBACK})
            continue
        obj.carved = (obj.box, obj.grid)
        obj.box = shape.box
        obj.grid = grid
        obj.latent = shape.latent.astype(np.float32)
        obj.flags = sorted(set(obj.flags) | {LEARNED})


def complete_perception(result: PerceptionResult, model_cfg: ModelConfig,
                        cfg: PerceptionConfig, mesh_cfg: MeshConfig, seed: int = 0,
                        frame: RGBDFrame | None = None) -> PerceptionResult:
    """The per-object stage after segmentation: a geometric PerceptionResult (its objects'
    pixels, boxes and carvings) completed in place by the net; returns it. With the frame
    (and model_cfg.empty_seen_free) the learned grids keep out of the seen free space."""
    t0 = time.perf_counter()
    runner = completion_runner(model_cfg)
    seen = (result.table, frame) if frame is not None and model_cfg.empty_seen_free else None
    complete_objects(result.objects, runner, cfg, mesh_cfg, seed, seen)
    result.timings_s["learned_completion"] = time.perf_counter() - t0
    return result


def perceive_dreamup3d_completion(frame: RGBDFrame, model_cfg: ModelConfig,
                                  cfg: PerceptionConfig, mesh_cfg: MeshConfig, seed: int = 0
                                  ) -> PerceptionResult:
    """Geometric segmentation, boxes and carving, then the learned completion per object."""
    from real2sim.perception.geometric import perceive_geometric
    return complete_perception(perceive_geometric(frame, cfg, complete=True), model_cfg, cfg,
                               mesh_cfg, seed, frame)
