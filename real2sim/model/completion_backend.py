"""The `dreamup3d_completion` backend: segmentation -> per-object learned completion -> refit.

perception.geometric (table plane, segmentation, boxes, carving: the per-object stage's
inputs) -> for every object its own observed points and its carving in the canonical cube ->
CompletionNet (model/completion.py): shape-GRAF, min-volume box refit, object-GRAF -> the
object's box becomes the refit box and its grid the object-GRAF occupancy on a 48-64^3 grid
over the refit cube, remapped so the iso level chosen on validation data (stored with the
weights) lands on 0.5. Objects whose learned grid holds no solid keep the carving (flag
`learned_shape_fallback`); the others are flagged `learned_completion`.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch
from scipy import ndimage

from real2sim.config import MeshConfig, ModelConfig, PerceptionConfig, config_from_dict
from real2sim.errors import ConfigError, ModelError
from real2sim.model.completion import (CompletionConfig, CompletionInputs, CompletionNet,
                                       CompletionOutput, cube_boxes)
from real2sim.model.triplane import occupancy_from_sigma
from real2sim.model.weights import parse_checkpoint_config, read_checkpoint
from real2sim.types import (ObjectEstimate, OccupancyGrid, OrientedBox, PerceptionResult,
                            RGBDFrame, TablePlane)

MIN_GRID, MAX_GRID = 48, 64  # inference grid cells per cube edge
LEARNED = "learned_completion"
FALLBACK = "learned_shape_fallback"
_MODELS: dict[tuple[str, str, int], CompletionNet] = {}


def cube_edge(extents: np.ndarray, cfg: CompletionConfig) -> float:
    """The canonical cube edge of a box (CompletionConfig.box_margin x largest extent)."""
    return max(float(np.max(extents)) * cfg.box_margin, cfg.min_box_m)


def carving_in_cube(grid: OccupancyGrid, box: OrientedBox, cfg: CompletionConfig
                    ) -> np.ndarray:
    """(G_c^3,) float32 in [0, 1]: a box-frame grid trilinear at the voxel centres of the
    box's cube (C order, as model.compose.make_voxel_centres), 0 outside the grid."""
    g = cfg.carve_res
    c = (np.arange(g) + 0.5) / g * 2 - 1
    can = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)  # (G_c^3, 3)
    idx = (can * cube_edge(box.extents, cfg) / 2 - grid.origin_box) / grid.voxel_size
    return ndimage.map_coordinates(grid.occupancy, idx.T, order=1, cval=0.0).astype(np.float32)


def load_completion_model(path: str | Path, device: str | torch.device = "cpu"
                          ) -> CompletionNet:
    """CompletionNet in eval mode from a checkpoint written by train/completion_loop.py."""
    data = read_checkpoint(path)

    def parse(text: str) -> CompletionConfig:
        values = json.loads(text)
        if values.get("task") != "completion":
            raise ConfigError("not a completion checkpoint (no task = completion); it is a "
                              "DreamUp3D scene checkpoint: set model.completion_checkpoint")
        return config_from_dict(CompletionConfig, values.get("model", {}),
                                where="checkpoint config.model")

    cfg = parse_checkpoint_config(data, path, parse)
    model = CompletionNet(cfg)
    try:
        model.load_state_dict(data["state_dict"])
    except RuntimeError as exc:
        raise ModelError(f"{path}: weights do not match the stored config ({exc}); retrain")
    return model.to(device).eval()


def get_completion_model(cfg: ModelConfig) -> tuple[CompletionNet, torch.device]:
    """Load (once per process, reloaded when the file changes) cfg.completion_checkpoint."""
    from real2sim.model.backend import resolve_checkpoint
    use_cuda = cfg.device == "cuda" or (cfg.device == "auto" and torch.cuda.is_available())
    device = torch.device("cuda" if use_cuda else "cpu")
    path = resolve_checkpoint(cfg.completion_checkpoint)
    key = (str(path), device.type, path.stat().st_mtime_ns if path.is_file() else 0)
    if key not in _MODELS:
        _MODELS[key] = load_completion_model(path, device)
    return _MODELS[key], device


def object_inputs(objects: list[ObjectEstimate], cfg: CompletionConfig, seed: int,
                  device: torch.device) -> CompletionInputs:
    """A batch (B = len(objects)) of each object's N observed points (seeded sample) and
    carving in its box's cube."""
    rng = np.random.default_rng(seed)
    pts, cols = [], []
    for obj in objects:
        pick = rng.choice(len(obj.points_table), cfg.input_points,
                          replace=len(obj.points_table) < cfg.input_points)
        pts.append(obj.points_table[pick])
        cols.append(obj.colors[pick])

    def tensor(a) -> torch.Tensor:
        return torch.as_tensor(np.stack(a), dtype=torch.float32, device=device)

    boxes = cube_boxes(tensor([o.box.center for o in objects]),
                       tensor([o.box.rotation for o in objects]),
                       tensor([o.box.extents for o in objects]), cfg)
    carved = tensor([carving_in_cube(o.grid, o.box, cfg) for o in objects])  # (B, G_c^3)
    return CompletionInputs(tensor(pts), tensor(cols), boxes, carved)


def remap_iso(phi: np.ndarray, iso: float) -> np.ndarray:
    """Piecewise-linear map of [0, 1] that sends iso to 0.5 (the mesh stage's level)."""
    return np.where(phi <= iso, 0.5 * phi / iso, 0.5 + 0.5 * (phi - iso) / (1.0 - iso))


def learned_grid(model: CompletionNet, out: CompletionOutput, i: int, voxel_m: float
                 ) -> OccupancyGrid:
    """Object-GRAF occupancy of object i on a G^3 grid (48..64) over its refit cube, box
    frame, iso level remapped to 0.5."""
    size = float(out.object_boxes.size[i, 0])
    g = int(np.clip(np.ceil(size / voxel_m), MIN_GRID, MAX_GRID))
    c = (torch.arange(g, dtype=torch.float32) + 0.5) / g * 2 - 1
    pts = torch.stack(torch.meshgrid(c, c, c, indexing="ij"), -1).reshape(1, -1, 3)  # (1, g^3, 3)
    with torch.no_grad():
        sigma = model.object_graf.query(out.object_planes[i:i + 1], out.carved_object[i:i + 1],
                                        pts.to(out.object_planes.device))  # (1, g^3)
    phi = occupancy_from_sigma(sigma)
    occ = remap_iso(phi.view(g, g, g).cpu().numpy(), float(model.iso_level))
    voxel = size / g
    return OccupancyGrid(occupancy=occ.astype(np.float32),
                         origin_box=np.full(3, -size / 2 + voxel / 2), voxel_size=voxel)


def empty_seen_free(grid: OccupancyGrid, box: OrientedBox, table: TablePlane,
                    frame: RGBDFrame) -> OccupancyGrid:
    """The grid with every voxel the camera saw through set to 0: the net may complete what
    the photo hides, never what it shows empty (the carving's own rule, applied after)."""
    from real2sim.perception.completion import seen_free
    centers_table = grid.centers_box() @ box.rotation.T + box.center
    free = seen_free(centers_table, table, frame, grid.voxel_size).reshape(grid.occupancy.shape)
    return OccupancyGrid(np.where(free, 0.0, grid.occupancy).astype(np.float32),
                         grid.origin_box, grid.voxel_size)


def complete_objects(objects: list[ObjectEstimate], model: CompletionNet,
                     device: torch.device, cfg: PerceptionConfig, mesh_cfg: MeshConfig,
                     seed: int = 0, seen: tuple[TablePlane, RGBDFrame] | None = None) -> None:
    """Replace each object's box and grid by the learned ones, in place (module docstring).
    seen: (table, frame) to empty the voxels the camera saw through (empty_seen_free)."""
    from real2sim.model.backend import grid_is_usable
    if not objects:
        return
    with torch.no_grad():
        out = model(object_inputs(objects, model.cfg, seed, device))
    for i, obj in enumerate(objects):
        grid = learned_grid(model, out, i, cfg.completion_voxel_m)
        boxes = out.object_boxes
        box = OrientedBox(center=boxes.center[i, 0].cpu().numpy().astype(float),
                          rotation=boxes.rotation[i, 0].cpu().numpy().astype(float),
                          extents=boxes.extents[i, 0].cpu().numpy().astype(float))
        if seen is not None:
            grid = empty_seen_free(grid, box, *seen)
        if not grid_is_usable(grid, mesh_cfg):
            obj.flags = sorted(set(obj.flags) | {FALLBACK})
            continue
        obj.carved = (obj.box, obj.grid)
        obj.box = box
        obj.grid = grid
        obj.latent = out.z_mu[i].cpu().numpy().astype(np.float32)
        obj.flags = sorted(set(obj.flags) | {LEARNED})


def complete_perception(result: PerceptionResult, model_cfg: ModelConfig,
                        cfg: PerceptionConfig, mesh_cfg: MeshConfig, seed: int = 0,
                        frame: RGBDFrame | None = None) -> PerceptionResult:
    """The per-object stage after segmentation: a geometric PerceptionResult (its objects'
    pixels, boxes and carvings) completed in place by the net; returns it. With the frame
    (and model_cfg.empty_seen_free) the learned grids keep out of the seen free space."""
    t0 = time.perf_counter()
    model, device = get_completion_model(model_cfg)
    seen = (result.table, frame) if frame is not None and model_cfg.empty_seen_free else None
    complete_objects(result.objects, model, device, cfg, mesh_cfg, seed, seen)
    result.timings_s["learned_completion"] = time.perf_counter() - t0
    return result


def perceive_dreamup3d_completion(frame: RGBDFrame, model_cfg: ModelConfig,
                                  cfg: PerceptionConfig, mesh_cfg: MeshConfig, seed: int = 0
                                  ) -> PerceptionResult:
    """Geometric segmentation, boxes and carving, then the learned completion per object."""
    from real2sim.perception.geometric import perceive_geometric
    return complete_perception(perceive_geometric(frame, cfg, complete=True), model_cfg, cfg,
                               mesh_cfg, seed, frame)
