"""Training of the learned segmentation head (model/seghead.py) on synth masks.

Samples: every view of every "train" scene of a `real2sim synth` data set (read through
synth.dataset.load_dataset), back-projected into the data set's table frame, the points above
the table (z > MIN_HEIGHT_M, the points the build segments) with their colours, normals
(perception.segment.estimate_normals, as at inference) and mask labels; up to
cache_points of them per view are cached once in one torch file.
Each step draws N points per sample and augments them for sim-to-real: rotation about z,
a small table tilt and height offset, point jitter, colour jitter (gain, bias, channel
permutation, grey, dropped colour) and normal noise. Loss: discriminative pull + push on
object points, BCE on foreground. Checkpoints (model/weights.py format, config JSON with a
"model" table) every checkpoint_every steps and at the time budget: `last.pt`, resumable.
Letters: N points, E embedding size.
"""
from __future__ import annotations

import dataclasses
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from real2sim.config import config_from_dict, load_config
from real2sim.errors import DataError, ModelError
from real2sim.model.seghead import (SegHeadConfig, SegmentationHead, discriminative_loss)
from real2sim.model.weights import read_checkpoint, save_weights
from real2sim.perception.backproject import backproject_pixels
from real2sim.perception.segment import estimate_normals
from real2sim.synth.dataset import load_dataset
from real2sim.train.checks import COMMON_BOUNDS, check_bounds
from real2sim.train.loop import choose_device
from real2sim.transforms import transform_points

MIN_HEIGHT_M = 0.003  # cached points lie at least this far above the table
WORKSPACE_HALF_M = 0.6  # and within |x|, |y| <= this (table frame)
TOP_M = 0.5  # and below this height
CHECKPOINT = "last.pt"


@dataclass(frozen=True)
class SegTrainConfig:
    model: SegHeadConfig = field(default_factory=SegHeadConfig)
    seed: int = 0  # seeds torch, the cache sampling and the augmentation
    steps: int = 20000  # optimiser steps in total (resume continues up to this)
    batch_size: int = 4  # views per step
    lr: float = 1e-3  # AdamW learning rate
    weight_decay: float = 1e-4  # AdamW weight decay
    push_weight: float = 1.0  # weight of the push term against pull (1)
    fg_weight: float = 1.0  # weight of the foreground BCE
    cache_points: int = 6000  # points cached per view (N per step are drawn from them)
    max_scenes: int = 0  # use only the first this many scenes (0 = all)
    checkpoint_every: int = 100  # steps between checkpoints
    log_every: int = 20  # steps between log.jsonl lines
    time_budget_s: float = 0.0  # stop (with a checkpoint) after this much wall time; 0 = off
    threads: int = 1  # torch CPU threads (the team shares two cores)
    device: str = "auto"  # "auto" (CUDA when present) | "cpu" | "cuda"


def load_seg_train_config(path: str | Path | None) -> SegTrainConfig:
    """configs/segmentation_cpu.toml: top-level training keys and a [model] table."""
    cfg = load_config(path, base=SegTrainConfig())
    check_bounds(cfg, path, COMMON_BOUNDS + (
        ("push_weight", 0.0, True), ("fg_weight", 0.0, True), ("cache_points", 1, True),
        ("max_scenes", 0, True)))
    return cfg


def prepare_view(depth_m: np.ndarray, color: np.ndarray, masks: np.ndarray, intrinsics,
                 table_from_cam: np.ndarray, count: int, rng: np.random.Generator
                 ) -> dict[str, np.ndarray] | None:
    """Up to `count` points of one view above the table: points (n, 3) table frame, colors
    (n, 3) [0, 1], normals (n, 3), labels (n,) (0 background, k+1 object k); None if empty."""
    pts_cam, flat = backproject_pixels(depth_m, intrinsics)
    pts = transform_points(table_from_cam, pts_cam)
    keep = ((pts[:, 2] > MIN_HEIGHT_M) & (pts[:, 2] < TOP_M)
            & (np.abs(pts[:, :2]) <= WORKSPACE_HALF_M).all(axis=1))
    if keep.sum() < 64:
        return None
    pts, flat = pts[keep], flat[keep]
    normals = estimate_normals(pts, table_from_cam[:3, 3])
    pick = rng.permutation(len(pts))[:count]
    return {"points": pts[pick].astype(np.float32), "normals": normals[pick].astype(np.float32),
            "colors": (color.reshape(-1, 3)[flat[pick]] / 255.0).astype(np.float32),
            "labels": masks.reshape(-1)[flat[pick]].astype(np.int64)}


def build_seg_cache(data_dir: str | Path, cfg: SegTrainConfig, cache_path: Path,
                    progress: Callable[[dict], None] | None = None) -> list[dict]:
    """Per-view samples of the train scenes (cached in cache_path, reused when present)."""
    if cache_path.is_file():
        return torch.load(cache_path, weights_only=True)["samples"]
    dataset = load_dataset(data_dir)
    n = len(dataset) if cfg.max_scenes <= 0 else min(cfg.max_scenes, len(dataset))
    rng = np.random.default_rng(cfg.seed)
    samples = []
    for i in range(n):
        scene = dataset.load_scene(i)
        if scene.split != "train":
            continue
        for view in scene.views:
            s = prepare_view(view.depth_m, view.color, view.masks, view.intrinsics,
                             view.world_from_cam, cfg.cache_points, rng)
            if s is not None:
                samples.append({k: torch.from_numpy(v) for k, v in s.items()})
        if progress is not None:
            progress({"cache_scene": i + 1, "of": n})
    if not samples:
        raise DataError(f"{data_dir}: no train-split view has points above the table")
    cache_path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"samples": samples}, cache_path.with_suffix(".tmp"))
    os.replace(cache_path.with_suffix(".tmp"), cache_path)
    return samples


def augment(sample: dict, n: int, g: torch.Generator) -> dict[str, torch.Tensor]:
    """N points of one cached view, augmented (module docstring)."""
    total = sample["points"].shape[0]
    pick = torch.randint(0, total, (n,), generator=g) if total < n else \
        torch.randperm(total, generator=g)[:n]
    pts, nrm = sample["points"][pick].clone(), sample["normals"][pick].clone()
    col, lab = sample["colors"][pick].clone(), sample["labels"][pick]
    u = lambda lo, hi, *shape: lo + (hi - lo) * torch.rand(*shape, generator=g)  # noqa: E731
    a, tilt = float(u(-np.pi, np.pi, 1)), u(-0.02, 0.02, 2)
    c, s = np.cos(a), np.sin(a)
    rot = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float32)
    rot[2, :2] = tilt  # a small tilt of the estimated support (first order)
    rot[:2, 2] = -tilt
    pts = pts @ rot.T + torch.randn(n, 3, generator=g) * 0.001
    pts[:, 2] += float(u(-0.002, 0.002, 1))
    nrm = torch.nn.functional.normalize(nrm @ rot.T + torch.randn(n, 3, generator=g) * 0.05,
                                        dim=1)
    col = col[:, torch.randperm(3, generator=g)] * u(0.6, 1.4, 3) + u(-0.15, 0.15, 3)
    if float(u(0, 1, 1)) < 0.25:
        col = col.mean(dim=1, keepdim=True).expand(-1, 3)
    if float(u(0, 1, 1)) < 0.1:
        col = torch.full_like(col, 0.5)
    col = (col + torch.randn(n, 3, generator=g) * 0.03).clamp(0, 1)
    return {"points": pts, "normals": nrm, "colors": col, "labels": lab}


def seg_losses(model: SegmentationHead, batch: list[dict], cfg: SegTrainConfig,
               device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
    """Loss terms of a batch of augmented samples: total, pull, push, fg."""
    stacked = {k: torch.stack([b[k] for b in batch]).to(device) for k in batch[0]}
    emb, fg = model(stacked["points"], stacked["colors"], stacked["normals"])
    labels = stacked["labels"]
    pulls, pushes = zip(*(discriminative_loss(emb[i], labels[i]) for i in range(len(batch))))
    pull, push = torch.stack(pulls).mean(), torch.stack(pushes).mean()
    bce = torch.nn.functional.binary_cross_entropy_with_logits(fg, (labels > 0).float())
    total = pull + cfg.push_weight * push + cfg.fg_weight * bce
    return {"total": total, "pull": pull, "push": push, "fg": bce}


def _resume(path: Path, model, optimizer, cfg: SegTrainConfig, device: torch.device) -> int:
    data = read_checkpoint(path, map_location=device)
    stored = config_from_dict(SegHeadConfig, json.loads(data["config"]).get("model", {}))
    if stored != cfg.model:
        raise ModelError(f"{path}: checkpoint was trained with another model config; use a "
                         "new --out or --no-resume to start over")
    model.load_state_dict(data["state_dict"])
    if data.get("optimizer"):
        optimizer.load_state_dict(data["optimizer"])
    return int(data["step"])


def train_segmentation(data_dir: str | Path, cfg: SegTrainConfig, out_dir: str | Path,
                       resume: bool = True, progress: Callable[[dict], None] | None = None
                       ) -> Path:
    """Train the segmentation head; returns out_dir/last.pt (written atomically)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    samples = build_seg_cache(data_dir, cfg, out_dir / "cache" / "seg_samples.pt", progress)
    device = choose_device(cfg.device)
    model = SegmentationHead(cfg.model).to(device)
    optimizer = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    ckpt = out_dir / CHECKPOINT
    step = _resume(ckpt, model, optimizer, cfg, device) if resume and ckpt.is_file() else 0
    config_json = json.dumps(dataclasses.asdict(cfg), sort_keys=True)
    model.train()
    start = time.monotonic()
    while step < cfg.steps:
        g = torch.Generator().manual_seed(cfg.seed * 1_000_003 + step)  # resume repeats
        idx = torch.randint(0, len(samples), (cfg.batch_size,), generator=g).tolist()
        terms = seg_losses(model, [augment(samples[i], cfg.model.num_points, g)
                                   for i in idx], cfg, device)
        optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        optimizer.step()
        step += 1
        record = {"step": step, **{k: round(float(v.detach()), 5) for k, v in terms.items()},
                  "elapsed_s": round(time.monotonic() - start, 1)}
        if progress is not None:
            progress(record)
        if step % cfg.log_every == 0:
            with (out_dir / "log.jsonl").open("a") as f:
                f.write(json.dumps(record) + "\n")
        over = cfg.time_budget_s > 0 and time.monotonic() - start > cfg.time_budget_s
        if step % cfg.checkpoint_every == 0 or step == cfg.steps or over:
            save_weights(ckpt, model, step, config_json, optimizer.state_dict())
        if over:
            break
    if not ckpt.is_file():
        save_weights(ckpt, model, step, config_json, optimizer.state_dict())
    return ckpt


def export_segmentation(src: str | Path, dst: str | Path) -> Path:
    """Copy a segmentation checkpoint without the optimiser state (the shipped asset)."""
    data = read_checkpoint(src)
    model = SegmentationHead(config_from_dict(SegHeadConfig,
                                              json.loads(data["config"]).get("model", {})))
    model.load_state_dict(data["state_dict"])
    return save_weights(dst, model, int(data["step"]), data["config"])
