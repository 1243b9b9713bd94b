"""Training samples from a `real2sim synth` data set (read only through
real2sim.synth.dataset.load_dataset).

One sample = one input view of a scene: its back-projected, DBSCAN-filtered points
down-sampled to N with RGB (and synth instance labels for the optional mask loss), plus
supervision from ALL V views of the scene: a pool of surface pixels (table-frame points,
colours, camera centres) and reduced depth maps for the empty-voxel test. The data set's world
frame (view.world_from_cam) is the table frame: table top z = 0. Pre-processing is cached in
one torch file so CPU training spends its time in the network.
Letters: N points, V views, Q pool size (V x pool_per_view), P samples, h w depth maps.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from real2sim.errors import DataError, PerceptionError
from real2sim.model.pointcloud import crop_workspace, sample_clean_points, sample_fixed
from real2sim.perception.backproject import backproject_pixels
from real2sim.perception.plane import fit_plane_ransac
from real2sim.synth.dataset import SynthScene, load_dataset
from real2sim.train.config import TrainConfig
from real2sim.train.losses import LossBatch
from real2sim.transforms import transform_points

CACHE_VERSION = 4  # 4: the key cam_from_world became cam_from_table
# arrays stored once per scene (shared by its V input samples), indexed by "scene_index"
SCENE_KEYS = ("pool_points", "pool_colors", "pool_view", "origins", "depth", "cam_from_table",
              "intrinsics")


def prepare_scene_views(scene: SynthScene, cfg: TrainConfig, rng: np.random.Generator
                        ) -> tuple[list[dict[str, np.ndarray]], dict[str, np.ndarray]]:
    """Pre-process every view of one scene: (per-view input samples, the scene's shared
    supervision arrays) (see the module docstring)."""
    n = cfg.model.num_points
    pool_pts, pool_col, pool_view, origins, depths, cams, intr = [], [], [], [], [], [], []
    inputs = []
    for v, view in enumerate(scene.views):
        depth, color, masks = view.depth_m, view.color, view.masks
        table_from_cam = view.world_from_cam  # the synth world is the table frame
        pts_cam, flat = backproject_pixels(depth, view.intrinsics)
        pts_table = transform_points(table_from_cam, pts_cam)
        keep = crop_workspace(pts_table, cfg.workspace_half_m, cfg.workspace_top_m)
        pts_table, flat = pts_table[keep], flat[keep]
        cols = color.reshape(-1, 3)[flat].astype(np.float32) / 255.0
        labels = masks.reshape(-1)[flat].astype(np.int64)
        # supervision pool from this view (raw surface, no filtering needed for targets)
        pick = sample_fixed(cfg.pool_per_view, len(pts_table), rng)
        pool_pts.append(pts_table[pick]); pool_col.append(cols[pick])
        pool_view.append(np.full(len(pick), v, dtype=np.int64))
        origins.append(table_from_cam[:3, 3])
        st = cfg.depth_stride
        depths.append(depth[::st, ::st].astype(np.float32))
        cams.append(np.linalg.inv(table_from_cam))
        k = view.intrinsics
        intr.append([k.fx / st, k.fy / st, (k.cx + 0.5) / st - 0.5, (k.cy + 0.5) / st - 0.5])
        # input cloud of this view
        try:
            idx = sample_clean_points(pts_table, n, cfg.dbscan_eps_m, cfg.dbscan_min_points, rng)
        except PerceptionError as exc:
            raise DataError(f"{scene.path}/view_{v:02d}: {exc}; check the camera pose") from None
        sub = rng.choice(len(pts_table), min(len(pts_table), 3000), replace=False)
        plane, _ = fit_plane_ransac(pts_table[sub], 0.008, 100, rng)
        plane = plane if plane[2] >= 0 else -plane  # normal up, so -d / c is the table height
        plane_z = float(np.clip(-plane[3] / max(plane[2], 1e-3), -0.03, 0.03))
        inputs.append({"points": pts_table[idx], "colors": cols[idx], "labels": labels[idx],
                       "plane_z": np.float32(plane_z)})
    shared = {"pool_points": np.concatenate(pool_pts), "pool_colors": np.concatenate(pool_col),
              "pool_view": np.concatenate(pool_view), "origins": np.stack(origins),
              "depth": np.stack(depths), "cam_from_table": np.stack(cams),
              "intrinsics": np.asarray(intr)}
    return inputs, shared


def cache_key(data_dir: Path, cfg: TrainConfig, n_scenes: int) -> str:
    parts = [str(data_dir.resolve()), n_scenes, cfg.model.num_points, cfg.pool_per_view,
             cfg.depth_stride, cfg.seed, cfg.workspace_half_m, cfg.workspace_top_m,
             cfg.dbscan_eps_m, cfg.dbscan_min_points, CACHE_VERSION]
    return hashlib.sha1(json.dumps(parts).encode()).hexdigest()[:12]


def build_cache(data_dir: str | Path, cfg: TrainConfig, cache_dir: str | Path,
                progress=None) -> Path:
    """Pre-process the data set once; returns the cache path (reused when it exists)."""
    data_dir, cache_dir = Path(data_dir), Path(cache_dir)
    dataset = load_dataset(data_dir)
    n_scenes = len(dataset) if cfg.max_scenes <= 0 else min(cfg.max_scenes, len(dataset))
    path = cache_dir / f"cache_{cache_key(data_dir, cfg, n_scenes)}.pt"
    if path.is_file():
        return path
    rng = np.random.default_rng(cfg.seed)
    samples, scenes = [], []
    for i in range(n_scenes):
        inputs, shared = prepare_scene_views(dataset.load_scene(i), cfg, rng)
        samples.extend({**x, "scene_index": np.int64(i)} for x in inputs)
        scenes.append(shared)
        if progress is not None:
            progress({"cache_scene": i + 1, "of": n_scenes})
    stacked = {**stack_arrays(samples, data_dir), **stack_arrays(scenes, data_dir)}
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    torch.save(stacked, tmp)
    os.replace(tmp, path)
    return path


def stack_arrays(items: list[dict[str, np.ndarray]], data_dir: Path) -> dict[str, torch.Tensor]:
    """Stack same-shaped per-item arrays into tensors (float32 / int64)."""
    for it in items:
        for k, v in it.items():
            if np.shape(v) != np.shape(items[0][k]):
                raise DataError(f"{data_dir}: scenes differ in '{k}' shape ({np.shape(v)} vs "
                                f"{np.shape(items[0][k])}); use one camera size and view count")
    out = {k: torch.as_tensor(np.stack([it[k] for it in items])) for k in items[0]}
    return {k: v.float() if v.is_floating_point() else v for k, v in out.items()}


class SceneSamples(Dataset):
    """Cached samples; each __getitem__ draws fresh surface/empty/sparsity samples from a
    generator seeded by (seed, call count), so a run is reproducible."""

    def __init__(self, cache_path: str | Path, cfg: TrainConfig):
        self.data = torch.load(cache_path, weights_only=True)
        self.cfg = cfg
        self.calls = 0

    def __len__(self) -> int:
        return int(self.data["points"].shape[0])  # samples (scenes x views)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        cfg = self.cfg
        g = torch.Generator().manual_seed(cfg.seed * 1_000_003 + self.calls)
        self.calls += 1
        j = int(self.data["scene_index"][i])
        d = {k: v[j] if k in SCENE_KEYS else v[i] for k, v in self.data.items()}
        q = d["pool_points"].shape[0]
        pick = torch.randint(0, q, (cfg.surface_samples,), generator=g)
        surf = d["pool_points"][pick]
        origin = d["origins"][d["pool_view"][pick]]
        length = (surf - origin).norm(dim=-1).clamp(min=1e-3)
        # uniform on the segment, stopping a margin short of the surface
        t = torch.rand(cfg.surface_samples, generator=g) * (1 - cfg.empty_margin_m / length)
        empty = origin + t.unsqueeze(-1) * (surf - origin)
        half, top = cfg.workspace_half_m, cfg.workspace_top_m
        lo = torch.tensor([-half, -half, -0.1])
        hi = torch.tensor([half, half, top])
        sparse = lo + torch.rand(cfg.sparsity_samples, 3, generator=g) * (hi - lo)
        return {"points": d["points"], "colors": d["colors"], "labels": d["labels"],
                "surf_points": surf, "surf_colors": d["pool_colors"][pick],
                "empty_points": empty, "empty_weight": length / length.mean(),
                "depth": d["depth"], "cam_from_table": d["cam_from_table"],
                "intrinsics": d["intrinsics"], "sparsity_points": sparse,
                "plane_z": d["plane_z"]}


def collate_batch(items: list[dict[str, torch.Tensor]]) -> LossBatch:
    return LossBatch(**{k: torch.stack([it[k] for it in items]) for k in items[0]})
