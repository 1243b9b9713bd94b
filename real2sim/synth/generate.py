"""Write a synthetic data set (format version 2, docs/data_format.md).

Each scene depends only on (seed, scene index): its random streams are children of
SeedSequence([seed, index]), so scenes are independent, run in any order on any worker and
the same seed gives byte-identical files. The data set is written into a hidden sibling
folder and renamed into place only when complete, so a crash never leaves a half data set.
"""
from __future__ import annotations

import dataclasses
import os
import shutil
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from pathlib import Path

from real2sim.errors import ConfigError, OutputError
from real2sim.synth.config import SynthConfig
from real2sim.synth.dataset import FORMAT_NAME, FORMAT_VERSION
from real2sim.synth.compose import generate_scene
from real2sim.synth.library import build_library
from real2sim.synth.write import format_json, write_json  # noqa: F401 (format_json re-exported)

ProgressFn = Callable[[int, int], None]


def generate_dataset(out_dir: str | Path, n_scenes: int, n_views: int, seed: int,
                     cfg: SynthConfig | None = None, progress: ProgressFn | None = None,
                     overwrite: bool = False, workers: int | None = None) -> Path:
    """Generate `n_scenes` scenes of `n_views` views into out_dir; returns out_dir.

    progress(done, total) is called in the parent after each finished scene. Runs
    `workers` (default cfg.workers) processes, 1 = in-process; the output does not depend on
    it. OutputError when out_dir exists and not overwrite.
    """
    cfg = cfg or SynthConfig()
    if workers is not None:
        cfg = dataclasses.replace(cfg, workers=int(workers))
    cfg = cfg.validate()
    out_dir = Path(out_dir)
    if n_scenes < 1 or n_views < 1:
        raise OutputError(f"{out_dir}: need at least 1 scene and 1 view, got {n_scenes} scenes "
                          f"and {n_views} views")
    if out_dir.exists() and not overwrite:
        raise OutputError(f"{out_dir}: already exists; pass --overwrite or choose another folder")
    library = build_library(cfg)  # reads every mesh folder: fails before starting workers
    tmp = out_dir.parent / f".{out_dir.name}.partial"
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        if tmp.exists():
            shutil.rmtree(tmp)  # left by an interrupted run: never half-reuse it
        tmp.mkdir()
    except OSError as exc:
        raise OutputError(f"{tmp}: cannot create the output folder ({exc.strerror}); check "
                          "permissions and free space") from None
    jobs = [(tmp / f"scene_{i:05d}", seed, i, n_views, cfg) for i in range(n_scenes)]
    if cfg.workers == 1 or n_scenes == 1:
        for done, job in enumerate(jobs, start=1):
            generate_scene(*job)
            if progress:
                progress(done, n_scenes)
    else:
        try:
            _run_pool(jobs, cfg.workers, progress)
        except BrokenProcessPool:
            raise ConfigError(
                "synth: a worker process died. Scripts that call generate_dataset with "
                "workers > 1 must guard their entry point with `if __name__ == \"__main__\":` "
                "(workers are spawned); or set workers = 1") from None
    info = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "seed": int(seed),
            "scenes": n_scenes, "views": n_views, "config": cfg.to_dict(),
            "library": {**library.split_names(), "families": library.families()}}
    write_json(tmp / "dataset.json", info)
    if out_dir.exists():
        shutil.rmtree(out_dir)
    os.replace(tmp, out_dir)
    return out_dir


def _run_pool(jobs: list[tuple], workers: int, progress: ProgressFn | None) -> None:
    # spawn, not fork: the parent may hold open3d / torch thread pools that fork would break
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=get_context("spawn"),
                             initializer=_init_worker) as pool:
        futures = [pool.submit(generate_scene, *job) for job in jobs]
        for done, future in enumerate(as_completed(futures), start=1):
            future.result()  # re-raise a worker's error here
            if progress:
                progress(done, len(jobs))


def _init_worker() -> None:
    # each worker is single-threaded: the pool is the parallelism
    os.environ.setdefault("OMP_NUM_THREADS", "1")
