"""`real2sim train-segmentation`: training of the learned segmentation head (docs/model.md)."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from real2sim_cli.main import app, handles_errors, out
from real2sim_cli.train_commands import format_record, is_shown


@app.command("train-segmentation")
@handles_errors
def train_segmentation(
    data: Path = typer.Argument(..., help="a data set made by `real2sim synth` (train split)"),
    config: Optional[Path] = typer.Option(None, help="TOML (configs/segmentation_cpu.toml)"),
    out_dir: Path = typer.Option(Path("runs/segmentation_cpu"), "--out",
                                 help="checkpoint folder (last.pt, log.jsonl, cache/)"),
    resume: bool = typer.Option(True, help="continue from out/last.pt when present"),
    quiet: bool = typer.Option(False, help="no progress lines"),
) -> None:
    """Train the segmentation head (embedding + foreground) on synth masks; CPU or CUDA."""
    from real2sim.train.segmentation import load_seg_train_config
    from real2sim.train.segmentation import train_segmentation as run
    cfg = load_seg_train_config(config)

    def progress(record: dict) -> None:
        if not quiet and is_shown(record, cfg.log_every):
            every_term = [k for k in record if k not in ("step", "elapsed_s")]
            out.print(format_record(record, every_term), highlight=False)

    path = run(data, cfg, out_dir, resume=resume, progress=progress)
    if not quiet:
        out.print(f"checkpoint: {path}", highlight=False)


@app.command("export-segmentation")
@handles_errors
def export_segmentation(
    src: Path = typer.Argument(..., help="a segmentation checkpoint (runs/.../last.pt)"),
    dst: Path = typer.Argument(..., help="where to write the shipped asset"),
) -> None:
    """Write a segmentation checkpoint without its optimiser state (assets/models/...)."""
    from real2sim.train.segmentation import export_segmentation as export
    out.print(f"wrote {export(src, dst)}", highlight=False)
