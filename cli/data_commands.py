"""`real2sim synth` and `eval` (and, through train_commands, `train`): the data-set side of
the command line."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from real2sim_cli.main import app, err, handles_errors, out


@app.command()
@handles_errors
def synth(
    out_dir: Path = typer.Argument(..., help="output data set folder"),
    scenes: int = typer.Option(10, help="number of scenes"),
    views: int = typer.Option(4, help="views per scene"),
    seed: int = typer.Option(0, help="data set seed"),
    meshes: Optional[List[Path]] = typer.Option(
        None, help="folder of OBJ/STL meshes (YCB scans, meshes_extra with index.json); "
                   "repeat the flag for several (default: $REAL2SIM_MESHES, else "
                   "procedural shapes only)"),
    layout: Optional[List[str]] = typer.Option(
        None, help="sparse|clutter|stack|bin|edge|mixed (default mixed); repeat the flag to "
                   "cycle through several (equal counts)"),
    min_objects: Optional[int] = typer.Option(None, help="fewest objects per scene"),
    max_objects: Optional[int] = typer.Option(None, help="most objects per scene"),
    config: Optional[Path] = typer.Option(None, help="TOML overrides of SynthConfig"),
    workers: int = typer.Option(2, help="parallel processes"),
    overwrite: bool = typer.Option(False, help="replace an existing data set"),
    quiet: bool = typer.Option(False, help="no progress bar"),
) -> None:
    """Render a multi-view RGB-D tabletop data set with exact ground truth."""
    from rich.progress import Progress
    from real2sim.config import load_config
    from real2sim.synth.config import MESHES_ENV, SynthConfig, meshes_dirs_from_env
    from real2sim.synth.generate import generate_dataset
    from real2sim.config import merge_config
    cfg = load_config(config, base=SynthConfig())
    overrides = {k: v for k, v in {"min_objects": min_objects, "max_objects": max_objects,
                                    "meshes_dirs": [str(m) for m in meshes] if meshes
                                    else None,
                                    "layout": ",".join(layout) if layout else None}.items()
                 if v is not None}
    cfg = merge_config(cfg, overrides, where="flags")
    from_env = meshes_dirs_from_env()
    if not cfg.meshes_dirs and from_env:
        cfg = merge_config(cfg, {"meshes_dirs": list(from_env)}, where=f"${MESHES_ENV}")
    if not cfg.meshes_dirs and not quiet:
        err.print(f"note: no mesh folders (--meshes or ${MESHES_ENV}): procedural shapes only")
    with Progress(disable=quiet, console=out) as bar:
        task = bar.add_task("rendering scenes", total=scenes)
        generate_dataset(out_dir, scenes, views, seed, cfg, workers=workers, overwrite=overwrite,
                         progress=lambda done, total: bar.update(task, completed=done))
    if not quiet:
        out.print(f"wrote {scenes} scenes x {views} views to {out_dir}")


@app.command("eval")
@handles_errors
def evaluate(
    data: Path = typer.Argument(..., help="a data set made by `real2sim synth`"),
    backend: Optional[List[str]] = typer.Option(
        None, help="backend(s) to evaluate; repeat the flag (default: build's default "
                   "backend; dreamup3d with --matching)"),
    views: str = typer.Option("first", help="'first' or a view index to build from"),
    out_json: Optional[Path] = typer.Option(None, "--out", help="write metrics JSON here"),
    compare: bool = typer.Option(False, help="one table, backends as rows (paper Tables I/III)"),
    limit: Optional[int] = typer.Option(None, help="evaluate only the first N scenes"),
    layout: Optional[List[str]] = typer.Option(
        None, help="evaluate only scenes of this layout (sparse|clutter|stack|bin|edge); "
                   "repeat the flag for several"),
    config: Optional[Path] = typer.Option(None, help="TOML/JSON BuildConfig overrides"),
    quiet: bool = typer.Option(False, help="no progress bar"),
    matching: bool = typer.Option(False, help="instead: object matching between views 0 and 1 "
                                              "by latent z_k similarity (paper Table II)"),
) -> None:
    """Build every scene from one view with each backend and score it against ground truth."""
    from rich.progress import Progress
    from real2sim.config import load_config
    from real2sim.eval.runner import evaluate_dataset
    from real2sim_cli.render_eval import print_matching_report, print_report
    cfg = load_config(config)
    if matching:
        from real2sim.errors import ConfigError
        from real2sim.eval.matching import evaluate_object_matching
        from real2sim.eval.runner import write_eval_json
        chosen = backend or ["dreamup3d"]
        if len(chosen) != 1 or not chosen[0].startswith("dreamup3d"):
            raise ConfigError(f"--matching needs one backend with object latents (dreamup3d, "
                              f"dreamup3d_shape or dreamup3d_obsNN), got {', '.join(chosen)}; "
                              "drop --backend or pass --backend dreamup3d")
        with Progress(disable=quiet, console=out) as bar:
            task = bar.add_task("matching", total=None)
            result = evaluate_object_matching(
                data, cfg, backend=chosen[0], limit=limit,
                progress=lambda done, total: bar.update(task, completed=done, total=total))
        if out_json is not None:
            write_eval_json(result, out_json)
        print_matching_report(result, out)
        return
    from real2sim.config import BuildConfig
    backend = backend or [BuildConfig().backend]
    view = "first" if views == "first" else int(views)
    with Progress(disable=quiet, console=out) as bar:
        task = bar.add_task("evaluating", total=None)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        metrics = evaluate_dataset(data, backend, view=view, out_json=out_json, cfg=cfg,
                                   limit=limit, progress=progress, layouts=layout or None)
    print_report(metrics, out, compare=compare)


from real2sim_cli import train_commands  # noqa: E402,F401  registers train, export-checkpoint
from real2sim_cli import segmentation_commands  # noqa: E402,F401  registers train-segmentation
