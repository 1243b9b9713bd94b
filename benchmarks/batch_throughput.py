"""Throughput of `real2sim batch`: Ray and a plain multiprocessing pool, 1 and 2 workers.

    .venv/bin/python benchmarks/batch_throughput.py [--captures ../shared/data/real,assets/examples]
        [--workers 1,2] [--backends ray,processes] [--fast] [--update docs/benchmarks.md]

Every run builds the same captures (default: the real captures in ../shared/data/real plus the
bundled example) through real2sim.batch.runner.run_batch, the library call behind the
command, into a fresh output folder with a fresh, empty CoACD cache, so no run reuses another's
decompositions. The wall time counts what a user waits for: Ray's start and shutdown (or
the pool's start) and every build. The machine is shared, so the load average (`uptime`) is
recorded before and after each run. Prints a markdown section; --update replaces the section
between BEGIN and END markers in that file (appending it the first time) and leaves the rest
of the file alone. Raw numbers go to --work-dir/batch_results.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

BEGIN = "<!-- batch throughput: begin (benchmarks/batch_throughput.py --update rewrites it) -->"
END = "<!-- batch throughput: end -->"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    words = lambda text: [v.strip() for v in text.split(",") if v.strip()]  # noqa: E731
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--captures", type=words,
                   default=[str(REPO.parent / "shared" / "data" / "real"),
                            str(REPO / "assets" / "examples")],
                   help="comma list of batch inputs (folders or manifests), built together")
    p.add_argument("--workers", type=lambda t: [int(v) for v in words(t)], default=[1, 2])
    p.add_argument("--backends", type=words, default=["ray", "processes"])
    p.add_argument("--fast", action="store_true", help="build as `real2sim build --fast`")
    p.add_argument("--repeats", type=int, default=1,
                   help="rounds over every backend and worker count, interleaved so that a "
                        "change of the machine's load hits every setting alike; medians shown")
    p.add_argument("--work-dir", type=Path, default=REPO / "build" / "bench_batch")
    p.add_argument("--update", type=Path, help="markdown file whose batch section to replace")
    return p.parse_args(argv)


def load_average() -> str:
    return ", ".join(f"{v:.2f}" for v in os.getloadavg())


def git_commit() -> str:
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], cwd=REPO, text=True,
                              capture_output=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def collect_captures(inputs: list[str]) -> list:
    from real2sim.batch.inputs import discover_captures
    captures = [c for path in inputs for c in discover_captures(path)]
    return sorted(captures, key=lambda c: c.name)


def run_one(captures: list, backend: str, workers: int, fast: bool, work_dir: Path,
            round_index: int) -> dict:
    """One batch into a fresh OUT with a fresh CoACD cache; its summary plus the load."""
    from real2sim.batch.runner import BatchOptions, run_batch
    from real2sim.config import BuildConfig, fast_config
    run_dir = work_dir / f"{backend}_{workers}"
    shutil.rmtree(run_dir, ignore_errors=True)
    os.environ["REAL2SIM_CACHE_DIR"] = str(run_dir / "cache")  # empty: CoACD always runs
    cfg = fast_config(BuildConfig()) if fast else BuildConfig()
    load_before = load_average()
    summary = run_batch(captures, run_dir / "out", cfg,
                        BatchOptions(backend=backend, workers=workers))
    records = json.loads((run_dir / "out" / "batch.json").read_text())["captures"]
    peaks = [r["peak_rss_mib"] for r in records if r["peak_rss_mib"] is not None]
    return {"backend": backend, "workers": workers, "round": round_index,
            "wall_s": summary["wall_s"],
            "ok": summary["ok"], "failed": summary["failed"],
            "captures_per_minute": summary["captures_per_minute"],
            "build_s_sum": round(sum(r["time_s"] or 0.0 for r in records), 1),
            "peak_rss_mib_max": max(peaks) if peaks else None,
            "load_before": load_before, "load_after": load_average()}


def render_section(runs: list[dict], captures: list, fast: bool, argv: list[str]) -> str:
    names = ", ".join(c.name for c in captures)
    mode = "`--fast`" if fast else "default settings"
    lines = [
        BEGIN, "", "## Batch builds: `real2sim batch` throughput (hand-run, see below)", "",
        f"{len(captures)} captures ({names}), {mode}, each run into a fresh output folder "
        "with an empty CoACD cache. Reproduce with:", "",
        "    .venv/bin/python benchmarks/batch_throughput.py " + " ".join(argv), "",
        f"- Machine: {os.cpu_count()} CPU cores, {platform.processor() or platform.machine()}; "
        f"Python {platform.python_version()}; code: git {git_commit()}",
        "- Wall time: from the call until the last record is written, so it includes Ray's "
        "start and shutdown (or the pool's start) and every worker's imports.",
        "- Load average (1, 5, 15 min, from `uptime`) before and after each run: the machine "
        "is shared with other jobs, so any load above the batch's own workers makes the "
        "figures pessimistic.", "",
        "| backend | workers | captures | wall s (each round) | captures/min (median) | "
        "sum of build s (median) | peak RSS of a worker, MiB | load before / after (each round) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for backend, workers in dict.fromkeys((r["backend"], r["workers"]) for r in runs):
        mine = [r for r in runs if (r["backend"], r["workers"]) == (backend, workers)]
        ok = min(r["ok"] for r in mine)
        failed = max(r["failed"] for r in mine)
        walls = "; ".join(f"{r['wall_s']:.1f}" for r in mine)
        loads = "; ".join(f"{r['load_before']} / {r['load_after']}" for r in mine)
        lines.append(
            f"| {backend} | {workers} | {ok} ok, {failed} failed | {walls} | "
            f"{statistics.median(r['captures_per_minute'] for r in mine):.2f} | "
            f"{statistics.median(r['build_s_sum'] for r in mine):.1f} | "
            f"{max(r['peak_rss_mib_max'] for r in mine):.0f} | {loads} |")
    lines += ["", END]
    return "\n".join(lines) + "\n"


def update_document(path: Path, section: str) -> None:
    text = path.read_text() if path.is_file() else ""
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        tail = rest.split(END, 1)[1].lstrip("\n")
        text = head + section + ("\n" + tail if tail else "")
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text)


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    for name in ("MUJOCO_GL", "PYOPENGL_PLATFORM"):  # as the Makefile: previews render offscreen
        os.environ.setdefault(name, "osmesa")
    captures = collect_captures(args.captures)
    runs = []
    for round_index in range(args.repeats):
        for backend in args.backends:
            for workers in args.workers:
                print(f"round {round_index}: {backend}, {workers} worker(s), {len(captures)} "
                      "captures ...", flush=True)
                runs.append(run_one(captures, backend, workers, args.fast, args.work_dir,
                                    round_index))
                print(json.dumps(runs[-1]), flush=True)
    args.work_dir.mkdir(parents=True, exist_ok=True)
    (args.work_dir / "batch_results.json").write_text(json.dumps(runs, indent=1))
    section = render_section(runs, captures, args.fast, argv)
    print(section)
    if args.update:
        update_document(args.update, section)


if __name__ == "__main__":  # spawned pool processes re-import this file
    main()
