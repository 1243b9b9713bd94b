"""Training of the carving-conditioned completion net (`real2sim train` with a TOML whose
`task = "completion"`, configs/completion_cpu.toml): seeded, AdamW, resumable from
out_dir/checkpoint.pt (model + optimizer), JSON-lines log, a validation split (the last
`val_fraction` of the scenes) that picks the iso level stored with the weights, and
out_dir/best.pt (weights only) of the best validation volume IoU.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from real2sim.config import PerceptionConfig, load_config
from real2sim.errors import ConfigError
from real2sim.model.completion import CompletionConfig, CompletionNet, cube_boxes
from real2sim.model.completion_backend import read_completion_weights
from real2sim.model.compose import interpolate_voxels
from real2sim.model.noise import BatchShare
from real2sim.model.weights import save_weights
from real2sim.train.checkpoint import CHECKPOINT_NAME, resume_weights
from real2sim.train.checks import COMMON_BOUNDS, check_bounds, check_fraction_below_one
from real2sim.train.completion_data import (LabelConfig, ObjectSamples, check_labels,
                                            build_completion_cache)
from real2sim.train.completion_losses import (CompletionBatch, CompletionLossWeights,
                                              completion_losses, inside_cube,
                                              object_queries, volume_iou)
from real2sim.train.config import config_from_json, config_to_json
from real2sim.train.distributed import (any_rank, batch_share, data_parallel, is_main,
                                        main_first, mean_over_ranks)
from real2sim.train.loop import batch_indices, log_step, optimiser_step, start_run, step_noise

BEST_NAME = "best.pt"
ISO_CANDIDATES = tuple(round(0.2 + 0.05 * i, 2) for i in range(13))  # 0.2 .. 0.8


@dataclass(frozen=True)
class CompletionTrainConfig:
    task: str = "completion"  # marks the TOML for `real2sim train`
    model: CompletionConfig = field(default_factory=CompletionConfig)
    losses: CompletionLossWeights = field(default_factory=CompletionLossWeights)
    labels: LabelConfig = field(default_factory=LabelConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)  # the carving's
    seed: int = 0  # torch, batch order, point and query subsets
    steps: int = 20000  # optimiser steps in total (resume continues up to this)
    batch_size: int = 8  # objects per step
    queries: int = 1024  # labelled queries per object per step (half uniform, half near)
    lr: float = 1e-3  # AdamW peak learning rate (cosine decay to a tenth, learning_rate)
    weight_decay: float = 1e-4  # AdamW weight decay
    grad_clip: float = 5.0  # global gradient-norm clip
    val_fraction: float = 0.1  # last share of the scenes, never trained on
    val_objects: int = 200  # at most this many validation samples are scored
    val_every: int = 500  # steps between validations (iso level, best.pt)
    checkpoint_every: int = 200  # steps between checkpoints
    log_every: int = 20  # steps between log.jsonl lines
    time_budget_s: float = 0.0  # stop (with a checkpoint) after this much wall time; 0 = off
    device: str = "auto"  # "auto" | "cpu" | "cuda"
    threads: int = 1  # torch CPU threads (the team shares two cores)
    cache_workers: int = 1  # processes building the sample cache (before training starts)
    # a fresh run starts from these weights (a .pt checkpoint or an .npz export of a net
    # without the 3D carving branch); the added branch starts at zero, so at step 0 the net
    # answers what those weights answered
    init_from: str = ""


def config_task(path: str | Path) -> str:
    """The `task` key of a training TOML ("" when absent: the scene model's TrainConfig)."""
    import tomllib
    try:
        return str(tomllib.loads(Path(path).read_text()).get("task", ""))
    except (OSError, tomllib.TOMLDecodeError):
        return ""  # load_train_config reports the file's problem


# Beyond the common ones (train/checks.py).
_COMPLETION_BOUNDS = COMMON_BOUNDS + (
    ("queries", 2, True), ("grad_clip", 0.0, False), ("val_fraction", 0.0, False),
    ("val_objects", 1, True), ("val_every", 1, True), ("cache_workers", 1, True))


def load_completion_config(path: str | Path) -> CompletionTrainConfig:
    """The TOML's config, its label, cache and step settings checked before a run folder is
    made (one ConfigError line naming the key)."""
    cfg = load_config(path, base=CompletionTrainConfig())
    check_labels(cfg.labels)
    check_bounds(cfg, path, _COMPLETION_BOUNDS)
    check_fraction_below_one(cfg, path, "val_fraction",
                             "the last share of the scenes is held out, the rest trains")
    half = cfg.queries // 2
    if half > min(cfg.labels.uniform_queries, cfg.labels.surface_queries):
        raise ConfigError(f"{path}: queries = {cfg.queries} draws {half} uniform and {half} "
                          f"near-surface labels a step, but labels.uniform_queries = "
                          f"{cfg.labels.uniform_queries} and labels.surface_queries = "
                          f"{cfg.labels.surface_queries} are cached; lower queries or raise those")
    return cfg


def learning_rate(cfg: CompletionTrainConfig, step: int) -> float:
    """Cosine decay from cfg.lr to 0.1 cfg.lr over cfg.steps (a function of the step only, so
    a resumed run continues the same schedule)."""
    return cfg.lr * (0.1 + 0.45 * (1.0 + math.cos(math.pi * min(step / cfg.steps, 1.0))))


def collate(samples: ObjectSamples, index: list[int] | np.ndarray, cfg: CompletionTrainConfig,
            rng: np.random.Generator, device: torch.device, keep: slice = slice(None)
            ) -> CompletionBatch:
    """A CompletionBatch of the given samples: N random cached points, queries/2 uniform and
    queries/2 near-surface labelled points each. The subsets are drawn for all of index and
    the batch holds index[keep] (a data-parallel rank's share: its draws match one process's)."""
    n, half = cfg.model.input_points, cfg.queries // 2
    q_u = samples.labels.shape[1] - cfg.labels.surface_queries
    pts, qs = [], []
    for i in index:
        pts.append(rng.choice(samples.points.shape[1], n, replace=False))
        qs.append(np.r_[rng.choice(q_u, half, replace=False),
                        q_u + rng.choice(samples.labels.shape[1] - q_u, half, replace=False)])
    index = np.asarray(index)[keep]
    p_idx, q_idx = np.stack(pts)[keep], np.stack(qs)[keep]  # (B, N), (B, Q)

    def tensor(a):
        return torch.as_tensor(np.ascontiguousarray(a), dtype=torch.float32, device=device)

    rows = index[:, None]
    boxes = cube_boxes(tensor(samples.center[index]), tensor(samples.rotation[index]),
                       tensor(samples.extents[index]), cfg.model)
    uniform = torch.zeros(q_idx.shape, dtype=torch.bool, device=device)
    uniform[:, :half] = True
    return CompletionBatch(points_table=tensor(samples.points[rows, p_idx]),
                           colors=tensor(samples.colors[rows, p_idx]), boxes=boxes,
                           carved=tensor(samples.carved[index]) / 255.0,
                           queries=tensor(samples.queries[rows, q_idx]),
                           labels=tensor(samples.labels[rows, q_idx]), uniform=uniform)


def split_samples(samples: ObjectSamples, val_fraction: float
                  ) -> tuple[ObjectSamples, ObjectSamples]:
    """(train, validation) by scene index: the last val_fraction of the scenes validate."""
    n_scenes = int(samples.scene.max()) + 1
    first_val = n_scenes - max(1, int(round(val_fraction * n_scenes))) if val_fraction > 0 \
        else n_scenes
    is_val = samples.scene >= first_val
    return samples.subset(np.flatnonzero(~is_val)), samples.subset(np.flatnonzero(is_val))


def validate(model: CompletionNet, val: ObjectSamples, cfg: CompletionTrainConfig,
             device: torch.device) -> dict[str, float]:
    """Mean volume IoU (uniform queries) of the object-GRAF at each ISO_CANDIDATES level and
    of the carving; sets model.iso_level to the best level. Deterministic (fixed subset)."""
    if len(val) == 0:
        return {}
    rng = np.random.default_rng(12345)
    order = rng.permutation(len(val))[:cfg.val_objects]
    ious = {iso: [] for iso in ISO_CANDIDATES}
    carved_ious = []
    was_training = model.training
    model.eval()
    with torch.no_grad():
        for start in range(0, len(order), 16):
            batch = collate(val, order[start:start + 16], cfg, rng, device)
            out = model(batch.inputs())
            q_obj, phi = object_queries(model, out, batch)
            mask = batch.uniform & inside_cube(q_obj)
            for iso in ISO_CANDIDATES:
                ious[iso].append(volume_iou(phi > iso, batch.labels, mask))
            carved = interpolate_voxels(batch.carved, batch.queries) > 0.5
            carved_ious.append(volume_iou(carved, batch.labels,
                                          batch.uniform & inside_cube(batch.queries)))
    model.train(was_training)
    means = {iso: float(torch.cat(v).mean()) for iso, v in ious.items()}
    best = max(means, key=lambda iso: (means[iso], -abs(iso - 0.5)))
    model.iso_level.fill_(best)
    return {"val_iou": means[best], "val_iou_at_0.5": means[0.5], "val_iso": best,
            "val_carved_iou": float(torch.cat(carved_ious).mean()), "val_objects": len(order)}


def resume_state(path: Path, model: CompletionNet, optimizer: torch.optim.Optimizer,
                 cfg: CompletionTrainConfig, device: torch.device) -> tuple[int, float]:
    """Load checkpoint.pt into model and optimizer; returns (step, best validation IoU)."""
    step, state = resume_weights(path, model, cfg.model,
                                 partial(config_from_json, CompletionTrainConfig), device)
    if state:  # this task stores {"adamw": AdamW state, "best_val_iou": float}
        optimizer.load_state_dict(state["adamw"])
    return step, float(state.get("best_val_iou", -1.0))


def init_weights(path: str | Path, model: CompletionNet, cfg: CompletionTrainConfig,
                 device: torch.device) -> None:
    """Warm start: load path's weights; only the 3D carving branch (absent there) may be
    missing, and the two model configs may differ only in volume_channels."""
    theirs, arrays, _ = read_completion_weights(path)
    state = {k: torch.from_numpy(np.asarray(v)).to(device) for k, v in arrays.items()}
    if dataclasses.replace(theirs, volume_channels=cfg.model.volume_channels) != cfg.model:
        raise ConfigError(f"init_from {path}: its model config differs from this run's in "
                          "more than volume_channels; warm start needs the same net")
    result = model.load_state_dict(state, strict=False)
    added = ("carve_volume.", "volume_mlp.")
    wrong = list(result.unexpected_keys) + [k for k in result.missing_keys
                                            if not any(a in k for a in added)]
    if wrong:
        raise ConfigError(f"init_from {path}: weights do not fit this net ({wrong[:3]})")


class CompletionBatchLosses(torch.nn.Module):
    """The completion net's forward and losses as one module (DistributedDataParallel must
    see the whole graph; the losses query the net outside its forward)."""

    def __init__(self, model: CompletionNet, weights: CompletionLossWeights):
        super().__init__()
        self.model, self.weights = model, weights

    def forward(self, batch: CompletionBatch, noise: BatchShare) -> dict[str, torch.Tensor]:
        return completion_losses(self.model, self.model(batch.inputs(), noise), batch,
                                 self.weights)


def train_completion(data_dir: str | Path, cfg: CompletionTrainConfig, out_dir: str | Path,
                     resume: bool = True, progress: Callable[[dict], None] | None = None
                     ) -> Path:
    """Train the completion net on a synth data set; returns the path of checkpoint.pt.
    Inside a process group each rank trains on its share of every global batch, every rank
    validates (the same numbers: iso_level stays equal) and rank 0 writes the files."""
    out_dir, device = start_run(out_dir, cfg.seed, cfg.threads, cfg.device)
    samples = main_first(lambda: build_completion_cache(
        data_dir, cfg.model, cfg.perception, cfg.labels, out_dir / "cache", progress,
        cfg.cache_workers))
    offset, size = batch_share(cfg.batch_size)
    train_set, val_set = split_samples(samples, cfg.val_fraction)
    model = CompletionNet(cfg.model).to(device)
    optimizer = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    ckpt = out_dir / CHECKPOINT_NAME
    step, best_iou = 0, -1.0
    if resume and ckpt.is_file():
        step, best_iou = resume_state(ckpt, model, optimizer, cfg, device)
    elif cfg.init_from:
        init_weights(cfg.init_from, model, cfg, device)
    model.train()
    losses = data_parallel(CompletionBatchLosses(model, cfg.losses))
    start = time.monotonic()

    def save(path: Path, with_optimizer: bool) -> None:
        state = {"adamw": optimizer.state_dict(), "best_val_iou": best_iou}
        if is_main():
            save_weights(path, model, step, config_to_json(cfg),
                         state if with_optimizer else None)

    while step < cfg.steps:
        idx = batch_indices(step, cfg.batch_size, len(train_set), cfg.seed)
        rng = np.random.default_rng([cfg.seed, step])
        batch = collate(train_set, idx, cfg, rng, device, slice(offset, offset + size))
        terms = losses(batch, step_noise(cfg.seed, step, offset, size, cfg.batch_size, device))
        for group in optimizer.param_groups:
            group["lr"] = learning_rate(cfg, step)
        optimiser_step(model, optimizer, terms["total"], cfg.grad_clip)
        step += 1
        terms = mean_over_ranks(terms)
        record = {"step": step, **{k: round(float(v.detach()), 5) for k, v in terms.items()},
                  "lr": learning_rate(cfg, step - 1),
                  "elapsed_s": round(time.monotonic() - start, 1)}
        over_budget = cfg.time_budget_s > 0 and any_rank(
            time.monotonic() - start > cfg.time_budget_s, device)  # ranks stop together
        if step % cfg.val_every == 0 or step == cfg.steps or over_budget:
            record.update(validate(model, val_set, cfg, device))
            if record.get("val_iou", -1.0) > best_iou:
                best_iou = record["val_iou"]
                save(out_dir / BEST_NAME, with_optimizer=False)
        log_step(record, out_dir / "log.jsonl", progress,
                 step % cfg.log_every == 0 or "val_iou" in record)
        if step % cfg.checkpoint_every == 0 or step == cfg.steps or over_budget:
            save(ckpt, with_optimizer=True)
        if over_budget:
            break
    if not ckpt.is_file():
        save(ckpt, with_optimizer=True)
    return ckpt
