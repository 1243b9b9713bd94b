"""`real2sim batch`: many captures into scene folders, on Ray (or a process pool)."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from real2sim_cli.main import _build_config, app, err, handles_errors, out

BATCH_HELP = (
    "Build every capture of a folder or manifest into OUT/<name>/ (one Ray task each) and "
    "write OUT/batch.json and OUT/batch.csv.\n\n"
    "INPUT: sub-folders with color.png, depth.png and camera.json or intrinsics.json; "
    "NAME_color.png + NAME_depth.png pairs with one camera.json; or a .csv/.jsonl manifest of "
    "color, depth, camera[, extrinsics][, name] rows (paths relative to the manifest).\n\n"
    "Resumable: a capture whose scene folder is complete is skipped, so rerunning the same "
    "command after a failure or Ctrl-C builds only what is missing.\n\n"
    "Exit codes: 0 every capture built or skipped; 14 one or more captures failed (the others "
    "are built; batch.csv holds each failure's error and its `real2sim build` exit code); "
    "130 interrupted (finished scenes are kept); 3, 6, 10 ... as `real2sim build` when INPUT, "
    "an option or OUT is wrong (nothing is built).")


def _progress_bar(quiet: bool):
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)
    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("{task.fields[counts]}"), TimeElapsedColumn(),
                    TextColumn("ETA"), TimeRemainingColumn(), console=out, disable=quiet)


def _counts(done: dict) -> str:
    return f"ok {done['ok']} failed {done['failed']}"


def _print_summary(summary: dict, records: list[dict], out_root: Path) -> None:
    for record in sorted(records, key=lambda r: r["name"]):
        if record["status"] == "failed":
            err.print(f"[red]failed[/] {record['name']} (exit {record['exit_code']}): "
                      f"{record['error']}", highlight=False, soft_wrap=True)
    rate = summary["captures_per_minute"]
    out.print(f"{summary['ok']} built, {summary['failed']} failed, {summary['skipped']} "
              f"skipped in {summary['wall_s']:.1f} s"
              + (f" ({rate:.1f} captures/min)" if rate else "")
              + f"; records in {out_root / 'batch.csv'}", highlight=False)


@app.command(help=BATCH_HELP)
@handles_errors
def batch(
    input_path: Path = typer.Argument(..., metavar="INPUT",
                                      help="folder of captures, or a manifest .csv / .jsonl"),
    out_dir: Path = typer.Option(..., "--out", help="output folder: OUT/<name>/ per capture"),
    workers: Optional[int] = typer.Option(
        None, help="builds at once (default: the core count; on a cluster, its CPUs)"),
    address: Optional[str] = typer.Option(
        None, help="an existing Ray cluster: auto | ray://HOST:PORT (default: a local Ray)"),
    backend: str = typer.Option("ray", help="ray | processes (plain multiprocessing)"),
    task_memory: float = typer.Option(
        1.5, help="GiB of memory Ray reserves per build (a 640x480 build peaks at 0.7 GB)"),
    overwrite: bool = typer.Option(False, help="rebuild complete scenes too"),
    camera: Optional[str] = typer.Option(
        None, help="camera file or preset for captures without one of their own"),
    config: Optional[Path] = typer.Option(None, help="TOML/JSON config overrides, every build"),
    fast: bool = typer.Option(False, help="every build as `real2sim build --fast`"),
    seed: Optional[int] = typer.Option(None, help="seed of every build (default 0)"),
    build_backend: Optional[str] = typer.Option(
        None, help="perception backend of every build (build's --backend; default dreamup3d_completion)"),
    depth_scale: Optional[float] = typer.Option(None, help="metres per depth unit"),
    density: Optional[float] = typer.Option(None, help="object density, kg/m^3"),
    friction: Optional[float] = typer.Option(None, help="sliding friction"),
    collision: Optional[str] = typer.Option(None, help="auto | primitive | mesh"),
    allow_empty: bool = typer.Option(False, help="write table-only scenes when no object is found"),
    quiet: bool = typer.Option(False, help="no progress bar"),
    as_json: bool = typer.Option(False, "--json", help="print batch.json's summary as JSON"),
) -> None:
    from real2sim.batch.inputs import discover_captures
    from real2sim.batch.runner import BACKENDS, BatchOptions, run_batch
    from real2sim.errors import BatchFailed, ConfigError
    if backend not in BACKENDS:
        raise ConfigError(f"--backend {backend}: choose one of {', '.join(BACKENDS)} (the "
                          "builds' perception backend is --build-backend)")
    if task_memory <= 0:
        raise ConfigError(f"--task-memory {task_memory}: must be a positive number of GiB")
    cfg = _build_config(config, fast=fast, backend=build_backend, seed=seed,
                        **{"scene.density_kg_m3": density, "scene.friction": friction,
                           "collision.mode": collision})
    captures = discover_captures(input_path, camera=camera)
    options = BatchOptions(backend=backend, workers=workers, address=address,
                           task_memory_bytes=int(task_memory * 2**30), overwrite=overwrite,
                           depth_scale=depth_scale, allow_empty=allow_empty)
    show = not (quiet or as_json)
    records: list[dict] = []
    done = {"ok": 0, "failed": 0}
    with _progress_bar(not show) as bar:
        task = bar.add_task("starting", total=None, counts="")

        def on_start(todo: int, skipped: list[dict]) -> None:
            records.extend(skipped)
            bar.update(task, total=todo, description=f"building ({len(skipped)} skipped)",
                       counts=_counts(done))

        def on_record(record: dict) -> None:
            records.append(record)
            done[record["status"]] += 1
            bar.update(task, advance=1, counts=_counts(done))

        try:
            summary = run_batch(captures, out_dir, cfg, options, on_start, on_record)
        except KeyboardInterrupt:
            bar.stop()
            err.print(f"[bold red]error:[/] interrupted: the {done['ok']} scene(s) built so far "
                      f"are complete in {out_dir} and listed in batch.json; rerun the same "
                      "command to build the rest", highlight=False, soft_wrap=True)
            raise typer.Exit(130) from None
    if as_json:
        print(json.dumps(summary, indent=2, sort_keys=True))
    elif not quiet:
        _print_summary(summary, records, out_dir)
    if summary["failed"]:
        first = next(r for r in sorted(records, key=lambda r: r["name"])
                     if r["status"] == "failed")
        raise BatchFailed(
            f"{summary['failed']} of {summary['total']} captures failed (first: {first['name']}, "
            f"exit {first['exit_code']}); see {out_dir / 'batch.csv'}, fix those inputs and "
            "rerun the same command (finished scenes are skipped)")
