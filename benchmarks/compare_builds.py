"""Wall time of `real2sim build` on the bundled example: this checkout against older commits.

    .venv/bin/python benchmarks/compare_builds.py ca004f9 bc8b58e [--repeats 5]

Each commit is exported (git archive) to a temporary folder and run with this checkout's venv
(PYTHONPATH puts its real2sim/ and cli/ first), so only the code differs. Builds are
interleaved (checkout, commit 1, commit 2, ... per repeat and mode) so all see the same load;
every build gets a fresh empty CoACD cache, as a new photo would. Prints the median and min
wall seconds per tree and mode (default, --fast) and the 1-minute load before and after.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "assets" / "examples" / "tabletop"
sys.path.insert(0, str(Path(__file__).resolve().parent))

from interleaved import build_once  # noqa: E402


def export_commit(commit: str, root: Path) -> Path:
    """The commit's tree under root/<commit>, with cli/ importable as real2sim_cli."""
    tree = root / commit
    tree.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", commit], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    (tree / "real2sim_cli").symlink_to(tree / "cli")
    return tree


def time_build(tree: Path, fast: bool, work: Path) -> float:
    """Wall seconds of one build of the example (interleaved.build_once: a new process, an
    empty CoACD cache)."""
    return build_once(tree, EXAMPLE, ["--fast"] if fast else [], work)[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("commits", nargs="+")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="r2s_compare_") as tmp:
        root = Path(tmp)
        trees = {"checkout": REPO} | {c: export_commit(c, root) for c in args.commits}
        times: dict[tuple[str, str], list[float]] = {}
        load_before = os.getloadavg()[0]
        for _ in range(args.repeats):
            for name, tree in trees.items():
                for mode in ("default", "fast"):
                    seconds = time_build(tree, mode == "fast", root)
                    times.setdefault((name, mode), []).append(seconds)
        print(f"load {load_before:.2f} -> {os.getloadavg()[0]:.2f}, {args.repeats} repeats")
        for (name, mode), values in times.items():
            print(f"{name:10s} {mode:8s} median {statistics.median(values):.2f} s, "
                  f"min {min(values):.2f} s")


if __name__ == "__main__":
    main()
