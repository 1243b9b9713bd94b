"""`real2sim train`, `export-checkpoint` and `export-completion`: training from the command line.

Progress lines come from the records real2sim.train.loop.train reports (one dict per logged
step); this module only formats and prints them.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from real2sim_cli.main import app, handles_errors, out

SHOWN_TERMS = ("total", "obs", "empty", "shape", "att", "sparsity", "mask", "kl", "occ_shape",
               "occ_object", "iou", "carved_iou", "val_iou", "val_carved_iou", "val_iso",
               "loss", "val_accuracy", "val_accuracy_rule", "threshold")


def format_record(record: dict, shown_terms=SHOWN_TERMS) -> str:
    """One progress line: step and each of shown_terms present (or the data-caching progress)."""
    if "cache_scene" in record:
        return f"caching scene {record['cache_scene']}/{record['of']}"
    terms = " ".join(f"{k}={record[k]:.4f}" for k in shown_terms if k in record)
    return f"step {record['step']} {terms} ({record['elapsed_s']:.0f} s)"


def is_shown(record: dict, log_every: int) -> bool:
    """Every 25th cached scene and the last; every log_every-th step."""
    if "cache_scene" in record:
        return record["cache_scene"] % 25 == 0 or record["cache_scene"] == record["of"]
    return record["step"] % log_every == 0


@app.command()
@handles_errors
def train(
    data: Path = typer.Argument(..., help="a data set made by `real2sim synth`"),
    config: Optional[Path] = typer.Option(None, help="training TOML (configs/small_cpu.toml ...)"),
    out_dir: Path = typer.Option(Path("runs/dreamup3d"), "--out", help="checkpoint folder"),
    resume: bool = typer.Option(True, help="continue from the last complete checkpoint"),
    quiet: bool = typer.Option(False, help="no progress display"),
    devices: int = typer.Option(1, help="data-parallel processes: N GPUs (NCCL) or N CPU "
                                "processes (gloo); batch_size stays the global batch. Under "
                                "torchrun leave it out"),
) -> None:
    """Train DreamUp3D (or, with `task = "completion"` in the TOML, the per-object completion
    net; with `task = "crease_join"`, the crease judge) on a synthetic data set (CUDA when
    present)."""
    from real2sim.train.completion_loop import config_task
    from real2sim.train.distributed import is_first_process, launch_training
    task = config_task(config) if config is not None else ""
    if task == "completion":
        from real2sim.train.completion_loop import load_completion_config, train_completion
        cfg = load_completion_config(config)
        train_model = train_completion
    elif task == "crease_join":
        from real2sim.train.crease_join import load_crease_join_config, train_crease_join
        cfg = load_crease_join_config(config)
        train_model = train_crease_join
    else:
        from real2sim.train.config import TrainConfig, load_train_config
        from real2sim.train.loop import train as train_model
        cfg = TrainConfig() if config is None else load_train_config(config)

    def progress(record: dict) -> None:
        if not quiet and is_shown(record, cfg.log_every):
            out.print(format_record(record), highlight=False)

    path = launch_training(train_model, data, cfg, out_dir, resume, progress, devices)
    if not quiet and is_first_process():
        out.print(f"checkpoint: {path}", highlight=False)


@app.command("export-checkpoint")
@handles_errors
def export_checkpoint(
    src: Path = typer.Argument(..., help="a training checkpoint (runs/.../checkpoint.pt)"),
    dst: Path = typer.Argument(..., help="where to write the shipped asset"),
) -> None:
    """Copy a training checkpoint without the optimizer state (the file model.checkpoint names)."""
    from real2sim.train.checkpoint import export_checkpoint as export
    out.print(str(export(src, dst)), highlight=False, soft_wrap=True)


@app.command("export-completion")
@handles_errors
def export_completion(
    src: Path = typer.Argument(..., help="a completion checkpoint (runs/.../best.pt)"),
    dst: Path = typer.Argument(..., help="the .npz to write (assets/models/...)"),
) -> None:
    """Write a completion checkpoint's weights as the .npz that builds read without torch
    (the file model.completion_checkpoint names)."""
    from real2sim.model.completion_torch import export_completion_weights
    out.print(str(export_completion_weights(src, dst)), highlight=False, soft_wrap=True)
