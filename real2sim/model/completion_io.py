"""What the completion net reads and gives, shared by its NumPy and torch runtimes
(model/completion_numpy.py, model/completion_torch.py) and by training: each object's inputs
(observed points, geometric box, carving in the cube), its learned shape, the weights file."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from real2sim.config import config_from_dict
from real2sim.errors import ConfigError, ModelError
from real2sim.model.completion_config import CompletionConfig
from real2sim.types import ObjectEstimate, OccupancyGrid, OrientedBox

MIN_GRID, MAX_GRID = 48, 64  # inference grid cells per cube edge


@dataclass
class LearnedShape:
    """One object's learned completion: the refit box, the object-GRAF grid over the refit
    cube (box frame, iso level at 0.5) and z_mu (L,)."""

    box: OrientedBox
    grid: OccupancyGrid
    latent: np.ndarray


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


def object_arrays(objects: list[ObjectEstimate], cfg: CompletionConfig, seed: int
                  ) -> tuple[np.ndarray, ...]:
    """The net's inputs for B = len(objects) objects, float32: each object's N observed
    points (B, N, 3) (a seeded sample) and colours (B, N, 3), the geometric boxes' centres
    (B, 3), rotations (B, 3, 3) and extents (B, 3), and the carving in each cube (B, G_c^3)."""
    rng = np.random.default_rng(seed)
    pts, cols = [], []
    for obj in objects:
        pick = rng.choice(len(obj.points_table), cfg.input_points,
                          replace=len(obj.points_table) < cfg.input_points)
        pts.append(obj.points_table[pick])
        cols.append(obj.colors[pick])
    arrays = (pts, cols, [o.box.center for o in objects], [o.box.rotation for o in objects],
              [o.box.extents for o in objects],
              [carving_in_cube(o.grid, o.box, cfg) for o in objects])
    return tuple(np.stack(a).astype(np.float32) for a in arrays)


def grid_cells(size_m: float, voxel_m: float) -> int:
    """Inference grid cells per edge of a cube of edge size_m: voxel_m voxels, 48..64."""
    return int(np.clip(np.ceil(size_m / voxel_m), MIN_GRID, MAX_GRID))


def remap_iso(phi: np.ndarray, iso: float) -> np.ndarray:
    """Piecewise-linear map of [0, 1] that sends iso to 0.5 (the mesh stage's level)."""
    return np.where(phi <= iso, 0.5 * phi / iso, 0.5 + 0.5 * (phi - iso) / (1.0 - iso))


def cube_grid(phi: np.ndarray, size_m: float, iso: float) -> OccupancyGrid:
    """An OccupancyGrid over a cube of edge size_m (box frame, centred) from phi (G, G, G) of
    its cell centres, the iso level remapped to 0.5."""
    voxel = size_m / phi.shape[0]
    return OccupancyGrid(occupancy=remap_iso(phi, iso).astype(np.float32),
                         origin_box=np.full(3, -size_m / 2 + voxel / 2), voxel_size=voxel)


def parse_completion_config(text: str, path: str | Path) -> CompletionConfig:
    """The CompletionConfig of a checkpoint's config JSON; ModelError when it is another
    kind of checkpoint or does not fit this version."""
    try:
        values = json.loads(text)
        if values.get("task") != "completion":
            raise ConfigError("not a completion checkpoint (no task = completion); it is a "
                              "DreamUp3D scene checkpoint: set model.completion_checkpoint")
        return config_from_dict(CompletionConfig, values.get("model", {}),
                                where="checkpoint config.model")
    except (ConfigError, ValueError, TypeError, AttributeError) as exc:
        raise ModelError(f"{path}: checkpoint config does not match this version of "
                         f"real2sim ({exc}); retrain the model") from None


def read_npz_weights(path: Path) -> tuple[CompletionConfig, dict, int]:
    """(config, state dict, step) of a .npz written by `real2sim export-completion`."""
    if not path.is_file():
        raise ModelError(f"{path}: completion weights not found; export a checkpoint with "
                         "`real2sim export-completion` or set model.completion_checkpoint")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        config, step = str(arrays.pop("__config__")), int(arrays.pop("__step__"))
    except (OSError, ValueError, KeyError) as exc:
        raise ModelError(f"{path}: cannot read completion weights ({type(exc).__name__}: "
                         f"{exc}); re-export it with `real2sim export-completion`") from None
    return parse_completion_config(config, path), arrays, step
