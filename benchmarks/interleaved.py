"""Wall time of `real2sim build` for several code trees and flag sets, interleaved.

    git archive d6bf0ad real2sim cli assets | tar -x -C /tmp/before   # a tree to compare
    .venv/bin/python benchmarks/interleaved.py --tree before=/tmp/before --tree after=. \
        --run after: --run after:--backend,geometric --run before: --repeats 5 \
        --photo assets/examples/tabletop --photo build/bench_startup/photo/scene_00000/view_00

Each build is a new process (`real2sim_cli.main:run`, the function the `real2sim` script
calls, with PYTHONPATH at the tree) with a new, empty CoACD cache, so it costs what a photo
the machine has never seen costs. One repeat runs every (photo, run) once, in order, so slow
minutes of a shared machine hit every run alike. Prints the median and the minimum wall
seconds per photo and run, the median of each stage of timings.json, and the 1-minute load
before and after.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def build_once(tree: Path, photo: Path, flags: list[str], work: Path) -> tuple[float, dict]:
    out, cache = work / "out", work / "cache"
    shutil.rmtree(out, ignore_errors=True)
    shutil.rmtree(cache, ignore_errors=True)
    env = {**os.environ, "PYTHONPATH": str(tree), "REAL2SIM_CACHE_DIR": str(cache),
           "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")}
    camera = ["--camera", str(photo / "camera.json")] if (photo / "camera.json").is_file() else []
    command = [sys.executable, "-c", "from real2sim_cli.main import run; run()", "build",
               str(photo / "color.png"), str(photo / "depth.png"), *camera, "--out", str(out),
               "--quiet", *flags]
    start = time.perf_counter()
    subprocess.run(command, env=env, check=True, capture_output=True, cwd=work)
    wall = time.perf_counter() - start
    return wall, json.loads((out / "timings.json").read_text())["timings_s"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tree", action="append", required=True, help="NAME=DIR")
    parser.add_argument("--run", action="append", required=True,
                        help="TREE:FLAGS, flags comma-separated (TREE: alone is the default)")
    parser.add_argument("--photo", action="append", type=Path, required=True)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    trees = {name: Path(path).resolve() for name, path in (t.split("=", 1) for t in args.tree)}
    runs = [(r.split(":", 1)[0], [f for f in r.split(":", 1)[1].split(",") if f]) for r in args.run]
    walls: dict = {}
    stages: dict = {}
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="r2s_interleaved_") as tmp:
        for _ in range(args.repeats):
            for photo in args.photo:
                for tree, flags in runs:
                    key = (photo.name if photo.name != "view_00" else photo.parent.name,
                           tree, " ".join(flags) or "default")
                    wall, timings = build_once(trees[tree], photo.resolve(), flags, Path(tmp))
                    walls.setdefault(key, []).append(wall)
                    for stage, seconds in timings.items():
                        stages.setdefault(key, {}).setdefault(stage, []).append(seconds)
    print(f"load {load_before:.2f} -> {os.getloadavg()[0]:.2f}, {args.repeats} repeats")
    for key, values in walls.items():
        top = sorted(((statistics.median(v), k) for k, v in stages[key].items()
                      if "." not in k), reverse=True)
        print(f"{' | '.join(key)} | median {statistics.median(values):.2f} s | min "
              f"{min(values):.2f} s | " + ", ".join(f"{k} {s:.2f}" for s, k in top))


if __name__ == "__main__":
    main()
