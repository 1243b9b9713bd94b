"""Soak test: many builds in ONE process must not grow its memory (issue 6).

Builds the bundled example (assets/examples/tabletop) N times through
real2sim.pipeline.build_scene with the `--fast` config (fidelity render on, preview off unless
--preview) into the same output folder (--overwrite, so every build also does the atomic
swap), and records the resident set size after each build (VmRSS from /proc/self/status after
gc.collect(), so only memory that is still referenced counts) and the peak (ru_maxrss).

    OMP_NUM_THREADS=1 MUJOCO_GL=osmesa .venv/bin/python benchmarks/soak.py \
        [--builds 30] [--baseline 5] [--bound-mb 50] [--preview] [--json out.json]

Prints a table and exits 1 when RSS after the last build exceeds RSS after build --baseline
by more than --bound-mb. The first builds are excluded because they import the pipeline's
libraries, fill the CoACD cache (one cache for the whole run: build 1 decomposes, the rest hit
it, as repeated builds of one scene do) and grow malloc arenas to their working size.
The default bound, 50 MB over 25 builds (2 MB a build), is over 15x the growth measured
(+1.9 to +3.2 MB, docs/errors.md) yet below what a real per-build leak adds: keeping one build's
frame and point clouds (640x480: colour, depth, labels and two (N, 3) float64 clouds of
~300k points, ~20 MB), its MjModel/MjData or an offscreen GL context (tens of MB) crosses it
within 3-25 builds.
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before open3d/coacd load their OpenMP runtime

from real2sim.config import BuildConfig, fast_config  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "assets" / "examples" / "tabletop"


def read_rss_mb() -> float:
    """Current resident set size of this process in MB (VmRSS), after a full collection."""
    gc.collect()
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # not Linux: peak


def read_peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def soak_config(cache_dir: Path, preview: bool) -> BuildConfig:
    """`--fast` with the CoACD cache in `cache_dir`; preview render only when asked."""
    import dataclasses
    cfg = fast_config(BuildConfig())
    return dataclasses.replace(
        cfg, decomposition=dataclasses.replace(cfg.decomposition, cache_dir=str(cache_dir)),
        render=dataclasses.replace(cfg.render, preview=preview))


def run_soak(builds: int, preview: bool, work: Path) -> list[dict]:
    """Build the example `builds` times; one row per build (rss_mb, peak_mb, seconds, objects)."""
    from real2sim.pipeline import build_scene
    cfg = soak_config(work / "cache", preview)
    rows = [{"build": 0, "rss_mb": read_rss_mb(), "peak_mb": read_peak_rss_mb(),
             "seconds": 0.0, "objects": 0}]
    for i in range(1, builds + 1):
        start = time.perf_counter()
        result = build_scene(EXAMPLE / "color.png", EXAMPLE / "depth.png", work / "scene", cfg,
                             overwrite=True)
        seconds = time.perf_counter() - start
        objects = len(result.objects)
        del result
        rows.append({"build": i, "rss_mb": read_rss_mb(), "peak_mb": read_peak_rss_mb(),
                     "seconds": seconds, "objects": objects})
        print(f"{i:5d} {rows[-1]['rss_mb']:9.1f} {rows[-1]['peak_mb']:9.1f} {seconds:8.2f} "
              f"{objects:7d}", flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--builds", type=int, default=30)
    parser.add_argument("--baseline", type=int, default=5, help="build whose RSS is the reference")
    parser.add_argument("--bound-mb", type=float, default=50.0,
                        help="allowed RSS growth from --baseline to the last build")
    parser.add_argument("--preview", action="store_true", help="also render preview.png")
    parser.add_argument("--json", type=Path, help="write the rows and verdict here")
    args = parser.parse_args(argv)
    if not 1 <= args.baseline < args.builds:
        parser.error("need 1 <= --baseline < --builds")

    print(f"{'build':>5} {'rss_mb':>9} {'peak_mb':>9} {'seconds':>8} {'objects':>7}")
    with tempfile.TemporaryDirectory(prefix="real2sim-soak-") as tmp:
        rows = run_soak(args.builds, args.preview, Path(tmp))
    base, last = rows[args.baseline], rows[-1]
    growth = last["rss_mb"] - base["rss_mb"]
    per_build = growth / (args.builds - args.baseline)
    passed = growth <= args.bound_mb
    print(f"RSS before the first build {rows[0]['rss_mb']:.1f} MB, after build {args.baseline} "
          f"{base['rss_mb']:.1f} MB, after build {args.builds} {last['rss_mb']:.1f} MB; peak "
          f"{last['peak_mb']:.1f} MB")
    print(f"growth from build {args.baseline} to {args.builds}: {growth:+.1f} MB "
          f"({per_build:+.2f} MB/build); bound {args.bound_mb:g} MB: "
          f"{'passed' if passed else 'FAILED'}")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "growth_mb": growth,
                                         "bound_mb": args.bound_mb, "passed": passed},
                                        indent=2) + "\n")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
