"""Glue for the `real2sim train` command and `python -m real2sim.train.run`: config loading, progress
lines on a console, the final summary."""
from __future__ import annotations

from pathlib import Path

from real2sim.train.config import TrainConfig, load_train_config
from real2sim.train.loop import train

SHOWN_TERMS = ("total", "obs", "empty", "shape", "att", "sparsity", "mask", "kl")


def format_record(record: dict) -> str:
    """One progress line: step and each loss term present."""
    if "cache_scene" in record:
        return f"caching scene {record['cache_scene']}/{record['of']}"
    terms = " ".join(f"{k}={record[k]:.4f}" for k in SHOWN_TERMS if k in record)
    return f"step {record['step']} {terms} ({record['elapsed_s']:.0f} s)"


def run_training(data: str | Path, config: str | Path | None, out_dir: str | Path,
                 resume: bool = True, console=None) -> Path:
    """Train with the TOML config (None = TrainConfig defaults); print progress lines to a
    rich console (or anything with .print) every `log_every` steps. Returns the checkpoint."""
    cfg = TrainConfig() if config is None else load_train_config(config)

    def progress(record: dict) -> None:
        if console is None:
            return
        if "cache_scene" in record:
            if record["cache_scene"] % 25 == 0 or record["cache_scene"] == record["of"]:
                console.print(format_record(record))
        elif record["step"] % cfg.log_every == 0:
            console.print(format_record(record))

    path = train(data, cfg, out_dir, resume=resume, progress=progress)
    if console is not None:
        console.print(f"checkpoint: {path}")
    return path
