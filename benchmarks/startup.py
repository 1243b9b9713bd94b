"""Start-up of `real2sim`: the import breakdown of a build, `real2sim --help`, the time from
process start to a build's first stage, and the decomposition pool (workers 1 vs 2).

    .venv/bin/python benchmarks/startup.py [--repeats 5] [--photo DIR] [--only help,imports,build]
        [--baseline-tree DIR]   # e.g. git archive c544d69 real2sim cli | tar -x -C DIR

Every build runs `real2sim build` in a new process (the console-script entry point,
real2sim_cli.main:run) on the same 640x480 photo with a new, empty decomposition cache, so
CoACD always runs: the cost of a photo the machine has never seen. Without --photo a sparse
5-object scene is generated once into --work-dir (seed --seed).

Figures (medians of --repeats):
- first stage: wall from spawning the process to the pipeline's first stage (`load`), read
  from a wrapper of pipeline._Timer.stage that this script installs in the child only;
- between stages: the gaps between one stage's end and the next one's start (light imports,
  the decomposition pool's start, scene.json); after last: the last stage's end to the
  process's exit (interpreter shutdown, the pool's workers joined);
- outside stages: the whole wall minus the stages' sum (the three above together);
- imports: `python -X importtime` of one build (workers = 1), the top-level modules by
  cumulative time, split at the first stage. -X importtime itself adds ~20-40 %.
The machine is shared: the load average (os.getloadavg, as `uptime`) is printed before and
after each block.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PYTHON = sys.executable
MARK = "real2sim-startup: first stage"

# Run in the child: record each pipeline stage's start and end (wall clock, one line each, so
# a crash keeps what was written) and mark the first stage on stderr, which splits
# -X importtime's output; then the real console-script entry point with the given argv.
PRELUDE = """import os, sys
if os.environ.get("R2S_TREE"):  # the baseline tree's code, not the editable install's
    sys.meta_path[:] = [f for f in sys.meta_path if "Editable" not in getattr(f, "__name__", "")]
"""
DRIVER = PRELUDE + f"""
import contextlib, time
import real2sim.pipeline as _pipeline
_stage = _pipeline._Timer.stage
_log = open(os.environ["R2S_STAGE_LOG"], "a", buffering=1)
@contextlib.contextmanager
def _logged(self, name):
    if _log.tell() == 0:
        sys.stderr.write({MARK!r} + "\\n")
    start = time.time()
    with _stage(self, name):
        yield
    _log.write(f"{{name}} {{start!r}} {{time.time()!r}}\\n")
_pipeline._Timer.stage = _logged
from real2sim_cli.main import run
sys.argv = ["real2sim"] + sys.argv[1:]
run()
"""


def load() -> str:
    return ", ".join(f"{v:.2f}" for v in os.getloadavg())


def make_photo(work_dir: Path, seed: int) -> Path:
    """A sparse 5-object 640x480 D435 view (real2sim synth); returns its view folder."""
    import dataclasses
    from real2sim.synth.config import SynthConfig
    from real2sim.synth.generate import generate_dataset
    data = work_dir / "photo"
    view = data / "scene_00000" / "view_00"
    if not (view / "depth.png").is_file():
        cfg = SynthConfig(layout="sparse", sensors=("d435",), workers=1, min_objects=5,
                          max_objects=5)
        generate_dataset(data, 1, 1, seed, dataclasses.replace(cfg), overwrite=True)
    return view


def children_cpu_s() -> float:
    """User + system CPU seconds of this script's finished children and theirs (a build's
    pool workers are reaped by the build, so they count)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def tree_env(tree: Path | None) -> dict:
    """The environment that runs `tree`'s real2sim and real2sim_cli (None: this checkout)."""
    if tree is None:
        return dict(os.environ)
    if not (tree / "real2sim_cli").exists():
        (tree / "real2sim_cli").symlink_to(tree / "cli")
    return {**os.environ, "PYTHONPATH": str(tree), "R2S_TREE": str(tree)}


def build_once(view: Path, work_dir: Path, workers: int, importtime: bool = False,
               extra_config: str = "", tree: Path | None = None) -> dict:
    """One `real2sim build` in a new process with an empty cache; its wall figures.
    extra_config: more TOML sections for the build's --config (the smoke test's small input);
    tree: run that source tree's code (see --baseline-tree)."""
    run_dir = Path(tempfile.mkdtemp(prefix="run-", dir=work_dir))
    config = run_dir / "config.toml"
    config.write_text(f'[decomposition]\nworkers = {workers}\ncache_dir = "{run_dir / "cache"}"\n'
                      + extra_config)
    log = run_dir / "stages.txt"
    cmd = [PYTHON, *(["-X", "importtime"] if importtime else []), "-c", DRIVER, "build",
           str(view / "color.png"), str(view / "depth.png"), "--camera", str(view / "camera.json"),
           "--out", str(run_dir / "out"), "--config", str(config), "--quiet"]
    start, cpu = time.time(), children_cpu_s()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=run_dir,
                          env={**tree_env(tree), "R2S_STAGE_LOG": str(log)})
    end, cpu = time.time(), children_cpu_s() - cpu
    if proc.returncode != 0:
        raise SystemExit(f"build failed ({proc.returncode}): {proc.stderr[-2000:]}")
    spans = sorted((float(a), float(b)) for _, a, b in
                   (line.split() for line in log.read_text().splitlines()))
    timings = json.loads((run_dir / "out" / "timings.json").read_text())["timings_s"]
    return {"wall": end - start, "cpu": cpu, "first_stage": spans[0][0] - start,
            "between_stages": sum(b[0] - a[1] for a, b in zip(spans, spans[1:])),
            "after_last_stage": end - spans[-1][1],
            "outside_stages": end - start - sum(b - a for a, b in spans),
            "stages": {k: v for k, v in timings.items() if "." not in k},
            "stderr": proc.stderr, "out": run_dir / "out"}


def import_breakdown(stderr: str, top: int) -> list[str]:
    """Top-level modules of -X importtime's output by cumulative ms, before and after MARK."""
    lines, phase = {"before": [], "after": []}, "before"
    for line in stderr.splitlines():
        if line.strip() == MARK:
            phase = "after"
        elif line.startswith("import time:") and "|" in line:
            _, cumulative, name = line.split("|")
            if not name.startswith("  ") and cumulative.strip().isdigit():
                lines[phase].append((int(cumulative) / 1000, name.strip()))
    out = []
    for phase, label in (("before", "before the first stage"), ("after", "during the build")):
        total = sum(ms for ms, _ in lines[phase])
        out.append(f"imports {label}: {total:.0f} ms in all (cumulative, top-level modules)")
        for ms, name in sorted(lines[phase], reverse=True)[:top]:
            out.append(f"  {ms:8.1f} ms  {name}")
    return out


def scene_files(out: Path) -> dict:
    """A written scene's content: scene.xml, meshes and preview.png as bytes, scene.json
    without its "config" (which records workers and cache_dir)."""
    files = {p.relative_to(out).as_posix(): p.read_bytes()
             for p in sorted(out.rglob("*")) if p.is_file()
             and p.name not in ("scene.json", "timings.json")}
    scene = json.loads((out / "scene.json").read_text())
    scene.pop("config")
    return {**files, "scene.json": scene}


def median(values) -> float:
    return statistics.median(values)


def help_wall(tree: Path | None) -> float:
    """Wall seconds of `real2sim --help` in a new process."""
    code = PRELUDE + "from real2sim_cli.main import run\nsys.argv = ['real2sim', '--help']\nrun()\n"
    start = time.perf_counter()
    subprocess.run([PYTHON, "-c", code], capture_output=True, check=True, cwd=tempfile.gettempdir(),
                   env=tree_env(tree))
    return time.perf_counter() - start


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--photo", type=Path, help="a folder with color.png, depth.png, camera.json")
    parser.add_argument("--work-dir", type=Path, default=REPO / "build" / "bench_startup")
    parser.add_argument("--seed", type=int, default=16)
    parser.add_argument("--top", type=int, default=12, help="modules listed per import block")
    parser.add_argument("--only", default="help,imports,build")
    parser.add_argument("--baseline-tree", type=Path,
                        help="another revision's code, from `git archive REV real2sim cli | tar "
                             "-x -C DIR`, measured in the same run, interleaved with this one")
    args = parser.parse_args(argv)
    only = set(args.only.split(","))
    args.work_dir.mkdir(parents=True, exist_ok=True)
    view = args.photo or make_photo(args.work_dir, args.seed)
    trees = {"current": None, **({"baseline": args.baseline_tree.resolve()}
                                 if args.baseline_tree else {})}
    print(f"photo: {view}; python: {PYTHON}; cores: {os.cpu_count()}")

    if "help" in only:
        before = load()
        walls: dict[str, list] = {name: [] for name in trees}
        for _ in range(args.repeats):
            for name, tree in trees.items():
                walls[name].append(help_wall(tree))
        for name, ws in walls.items():
            print(f"{name}: real2sim --help: median {median(ws):.3f} s of {args.repeats} "
                  f"(min {min(ws):.3f})")
        print(f"  load {before} -> {load()}")

    if "imports" in only:
        for name, tree in trees.items():
            before = load()
            run = build_once(view, args.work_dir, workers=1, importtime=True, tree=tree)
            print(f"{name}: -X importtime of one build (workers = 1); load {before} -> {load()}")
            print("\n".join(import_breakdown(run["stderr"], args.top)))

    if "build" in only:
        before = load()
        runs: dict[tuple, list] = {(name, w): [] for name in trees for w in (1, 2)}
        for _ in range(args.repeats):  # interleaved, so a load change hits every variant alike
            for name, workers in runs:
                runs[name, workers].append(build_once(view, args.work_dir, workers,
                                                      tree=trees[name]))
        print(f"build, new empty cache each, median of {args.repeats}; load {before} -> {load()}")
        print("code, workers | first stage s | between stages s | after last s | outside stages s"
              " | perception s | geometry s | total s | CPU s")
        for (name, workers), rs in runs.items():
            cells = [median(r[k] for r in rs) for k in ("first_stage", "between_stages",
                                                         "after_last_stage", "outside_stages")]
            cells += [median(r["stages"][k] for r in rs) for k in ("perception", "geometry")]
            cells += [median(r["wall"] for r in rs), median(r["cpu"] for r in rs)]
            print(f"{name}, {workers} | " + " | ".join(f"{c:.3f}" for c in cells))
        for rs in runs.values():  # keep the first of each for the comparison below
            for r in rs[1:]:
                shutil.rmtree(r["out"].parent, ignore_errors=True)
        first = {key: scene_files(rs[0]["out"]) for key, rs in runs.items()}
        for name in trees:  # the pool must not change a byte
            print(f"{name}: scene.xml, meshes, preview.png and scene.json (but its config) of "
                  f"workers 1 and 2 identical: {first[name, 1] == first[name, 2]}")
        if len(trees) > 1:  # expected only when the two revisions differ in start-up alone
            print(f"current and baseline scenes identical: "
                  f"{first['current', 1] == first['baseline', 1]}")


if __name__ == "__main__":
    main()
