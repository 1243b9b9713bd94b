"""The training loop: seeded, AdamW, CUDA when present (bf16 autocast there only), atomic
checkpoints every `checkpoint_every` steps, resumable, JSON-lines log."""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Callable

import torch

from real2sim.model.dreamup3d import DreamUp3D
from real2sim.model.noise import BatchShare
from real2sim.train.checkpoint import CHECKPOINT_NAME, resume_weights, save_checkpoint
from real2sim.train.config import TrainConfig, train_config_from_json
from real2sim.train.data import SceneSamples, build_cache, collate_batch
from real2sim.train.distributed import (any_rank, batch_share, choose_device, data_parallel,
                                        is_main, main_first, mean_over_ranks)
from real2sim.train.losses import LossBatch, compute_losses


def batch_indices(step: int, batch_size: int, n_samples: int, seed: int) -> list[int]:
    """Sample indices of a step: epochs are seeded permutations, so resume repeats exactly."""
    out = []
    for j in range(batch_size):
        flat = step * batch_size + j
        epoch, pos = divmod(flat, n_samples)
        perm = torch.randperm(n_samples, generator=torch.Generator().manual_seed(seed + epoch))
        out.append(int(perm[pos]))
    return out


def start_run(out_dir: str | Path, seed: int, threads: int, device: str
              ) -> tuple[Path, torch.device]:
    """Common start of a training run: out_dir created, torch seeded, CPU threads set (0 =
    torch's default), the device chosen. Returns (out_dir as a Path, device)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    if threads > 0:
        torch.set_num_threads(threads)
    return out_dir, choose_device(device)


def optimiser_step(model: torch.nn.Module, optimizer: torch.optim.Optimizer,
                   total: torch.Tensor, grad_clip: float) -> None:
    """Backward of the total loss, global gradient-norm clip, one optimiser step."""
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
    optimizer.step()


class BatchLosses(torch.nn.Module):
    """DreamUp3D's forward and losses of one batch as one module: DistributedDataParallel
    must see the whole graph, and the losses call the model's render/query methods outside
    its forward. Holds the model (its state_dict is not this module's)."""

    def __init__(self, model: DreamUp3D, cfg: TrainConfig):
        super().__init__()
        self.model, self.cfg = model, cfg

    def forward(self, batch: LossBatch, noise: BatchShare) -> dict[str, torch.Tensor]:
        device = batch.points.device
        with torch.autocast("cuda", dtype=torch.bfloat16, enabled=device.type == "cuda"):
            out = self.model(batch.points, batch.colors, generator=noise, plane_z=batch.plane_z)
            return compute_losses(self.model, out, batch, self.cfg, noise)


def step_noise(seed: int, step: int, offset: int, size: int, total: int,
               device: torch.device) -> BatchShare:
    """The noise of one step for samples [offset, offset + size) of a global batch of total:
    one generator per step, so resume and every rank draw the same numbers."""
    return BatchShare(torch.Generator(device=device).manual_seed(seed * 7919 + step),
                      offset, size, total)


def log_step(record: dict, log_path: Path, progress: Callable[[dict], None] | None,
             write: bool) -> None:
    """Report a step's record; append it to log.jsonl when `write` (rank 0 only)."""
    if progress is not None:
        progress(record)
    if write and is_main():
        with log_path.open("a") as f:
            f.write(json.dumps(record) + "\n")


def train(data_dir: str | Path, cfg: TrainConfig, out_dir: str | Path, resume: bool = True,
          progress: Callable[[dict], None] | None = None) -> Path:
    """Train DreamUp3D on a synth data set; returns the path of the last checkpoint.

    out_dir gets checkpoint.pt (latest, written atomically), log.jsonl (one line per
    `log_every` steps with every loss term) and cache/ (pre-processed samples). Inside a
    process group (train/distributed.py) each rank trains on its share of every global batch
    of cfg.batch_size samples and rank 0 writes the files.
    """
    out_dir, device = start_run(out_dir, cfg.seed, cfg.threads, cfg.device)
    cache = main_first(lambda: build_cache(data_dir, cfg, out_dir / "cache", progress))
    dataset = SceneSamples(cache, cfg)
    offset, size = batch_share(cfg.batch_size)
    model = DreamUp3D(cfg.model).to(device)
    optimizer = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    ckpt_path = out_dir / CHECKPOINT_NAME
    step = 0
    if resume and ckpt_path.is_file():
        step, optimizer_state = resume_weights(ckpt_path, model, cfg.model,
                                               train_config_from_json, device)
        if optimizer_state:
            optimizer.load_state_dict(optimizer_state)
    model.train()
    losses = data_parallel(BatchLosses(model, cfg))
    start = time.monotonic()
    while step < cfg.steps:
        dataset.calls = step * cfg.batch_size + offset  # resume draws the same samples
        idx = batch_indices(step, cfg.batch_size, len(dataset), cfg.seed)[offset:offset + size]
        batch = collate_batch([dataset[i] for i in idx]).to(device)
        terms = losses(batch, step_noise(cfg.seed, step, offset, size, cfg.batch_size, device))
        optimiser_step(model, optimizer, terms["total"], cfg.grad_clip)
        step += 1
        terms = mean_over_ranks(terms)
        record = {"step": step, **{k: round(float(v.detach()), 6) for k, v in terms.items()},
                  "elapsed_s": round(time.monotonic() - start, 2)}
        log_step(record, out_dir / "log.jsonl", progress,
                 step % cfg.log_every == 0 or step == cfg.steps)
        over_budget = cfg.time_budget_s > 0 and any_rank(
            time.monotonic() - start > cfg.time_budget_s, device)  # ranks stop together
        if is_main() and (step % cfg.checkpoint_every == 0 or step == cfg.steps or over_budget):
            save_checkpoint(ckpt_path, model, optimizer, step, cfg)
        if over_budget:  # shared CPU: the wall-time budget decides, steps is an upper bound
            break
    if is_main() and not ckpt_path.is_file():  # resumed at or beyond cfg.steps with no file
        save_checkpoint(ckpt_path, model, optimizer, step, cfg)
    return ckpt_path
