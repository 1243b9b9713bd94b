"""Time the whole build stage by stage, against the naive pipeline, and the 1-to-12 curve.

    .venv/bin/python benchmarks/run.py [--repeats 3] [--scenes example,synth] [--out docs/benchmarks.md]
    make bench                                          # the same with the defaults

Scenes: the bundled example (assets/examples/tabletop) and seeded synthetic scenes with
exactly k objects each (--synth-counts, default 2,3,5,8), generated with generate_dataset
into --work-dir (1 view, 640x480). Every build runs in `default` and `--fast` mode, each with
a fresh empty decomposition cache (DecompositionConfig.cache_dir) so the cache never hides
CoACD; after the repeats one rebuild reuses the last cache ("warm"). Stages: load,
perception (and its sub-stages), model (dreamup3d forward, when the checkpoint exists),
meshing and decomposition (the pipeline's `geometry` stage split by timing
real2sim.geometry.object's build_visual_mesh and the wait in DecompositionBatch.results),
mjcf, validation, fidelity, preview. Medians over --repeats.

The naive pipeline (benchmarks/naive.py) runs on the same perception result; both are scored
against the ground-truth meshes (volume IoU of the collision parts, part volume / gt volume)
and against their own mesh (hull excess = part volume / mesh volume, geometry/quality.py).
The curve builds scenes of k = 1, 2, 4, 6, 8, 10, 12 objects and fits time against the
number of objects built; the pixel curve builds one 5-object scene at 640x480, 960x720 and
1280x720 (stages.PIXEL_SIZES); both are drawn in --plot (benchmarks/plot.py). Writes --out (markdown) and <work-dir>/results.json.

This file is the command line; the measuring is in stages.py, the tables and markdown in
report.py.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(Path(__file__).resolve().parent)]

from real2sim.config import BuildConfig  # noqa: E402
from report import (NOTES_MARKER, command_line, describe_machine, make_tables,  # noqa: E402
                    print_tables, render_markdown)
from plot import write_scaling_plot  # noqa: E402
from stages import (MODES, bench_curve, bench_pixel_curve, bench_scene,  # noqa: E402
                    load_example_scene, make_synth_scenes, time_model)


def log(message: str) -> None:
    from rich.console import Console
    Console(stderr=True).print(f"[dim]bench[/dim] {message}", highlight=False)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ints = lambda text: [int(v) for v in text.split(",") if v.strip()]  # noqa: E731
    words = lambda text: [v.strip() for v in text.split(",") if v.strip()]  # noqa: E731
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=3, help="builds per scene and mode (median)")
    p.add_argument("--scenes", type=words, default=["example", "synth"],
                   help="comma list of: example, synth")
    p.add_argument("--synth-counts", type=ints, default=[2, 3, 5, 8],
                   help="objects per synthetic scene (one scene each)")
    p.add_argument("--modes", type=words, default=["default", "fast"], help="default, fast")
    p.add_argument("--curve", type=ints, default=[1, 2, 4, 6, 8, 10, 12],
                   help="object counts of the curve; empty string skips it")
    p.add_argument("--curve-modes", type=words, default=["default", "fast"])
    p.add_argument("--curve-repeats", type=int, default=1)
    p.add_argument("--pixel-curve", action=argparse.BooleanOptionalAction, default=True,
                   help="also time one 5-object scene at 640x480, 960x720 and 1280x720")
    p.add_argument("--plot", type=Path, default=REPO / "docs" / "benchmarks_scaling.png",
                   help="where the scaling plot (objects and pixels curves) is written")
    p.add_argument("--budget", type=float, default=120.0,
                   help="seconds per scene and mode after which no further repeat starts")
    p.add_argument("--naive-timeout", type=float, default=300.0,
                   help="seconds per object for the naive pipeline; 0 skips it")
    p.add_argument("--naive-scenes", type=words, default=["all"],
                   help="scenes the naive pipeline runs on: all, or names (example, synth_k05)")
    p.add_argument("--checkpoint", type=Path, default=REPO / BuildConfig().model.checkpoint,
                   help="dreamup3d checkpoint for the model row (skipped when absent)")
    p.add_argument("--seed", type=int, default=1, help="synthetic scenes' seed (curve: seed+1)")
    p.add_argument("--work-dir", type=Path, default=REPO / "build" / "bench")
    p.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks.md")
    p.add_argument("--render-only", action="store_true",
                   help="measure nothing: rewrite --out and --plot from <work-dir>/results.json")
    args = p.parse_args(argv)
    bad = [m for m in args.modes + args.curve_modes if m not in MODES]
    unknown = [s for s in args.scenes if s not in ("example", "synth")]
    if bad or unknown or args.repeats < 1 or args.curve_repeats < 1:
        p.error(f"unknown modes {bad} or scenes {unknown} (modes: default, fast; scenes: "
                "example, synth) or repeats < 1")
    return args


def run_benchmarks(args: argparse.Namespace, argv: list[str], log=print) -> dict:
    """Everything the command measures, as one JSON-ready dict (also written to
    <work-dir>/results.json and rendered into args.out)."""
    args.work_dir.mkdir(parents=True, exist_ok=True)
    results = {"machine": describe_machine(), "command": command_line(argv),
               "args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
               "load_start": list(os.getloadavg())}
    scenes = [load_example_scene()] if "example" in args.scenes else []
    if "synth" in args.scenes:
        scenes += make_synth_scenes(args.work_dir / "data", args.synth_counts, args.seed, "synth")
    results["scenes"] = [bench_scene(s, args, log) for s in scenes]
    model = [(s.name, time_model(s, args.checkpoint, args.repeats)) for s in scenes]
    results["model"] = {name: m for name, m in model if m is not None}
    results["model_checkpoint"] = str(args.checkpoint) if results["model"] else None
    results["curve"] = bench_curve(args, log) if args.curve else {}
    results["pixel_curve"] = bench_pixel_curve(args, log) if args.pixel_curve else {}
    results["load_end"] = list(os.getloadavg())
    (args.work_dir / "results.json").write_text(json.dumps(results, indent=1, default=float))
    return results


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    if args.render_only:  # the tables of an earlier run, e.g. after a change of report.py
        results = json.loads((args.work_dir / "results.json").read_text())
    else:
        results = run_benchmarks(args, argv, log=log)
    tables = make_tables(results)
    print_tables(tables)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    kept = args.out.read_text().partition(NOTES_MARKER)[2] if args.out.is_file() else ""
    args.out.write_text(render_markdown(results, tables) + "\n" + NOTES_MARKER + kept)
    plot = write_scaling_plot(results, args.plot)
    log(f"wrote {args.out}, {args.work_dir / 'results.json'}" + (f" and {plot}" if plot else ""))
    return 0


if __name__ == "__main__":  # spawned workers (CoACD pool, naive worker) re-import this file
    sys.exit(main())
