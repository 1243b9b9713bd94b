"""Run a batch: skip finished captures, build the rest on Ray (or a process pool), record all.

Each capture is one task of one CPU that builds OUT/<name>/ through `real2sim.pipeline`
exactly as `real2sim build` does. All tasks share one CoACD cache folder (resolved here, in
the driver, and handed to every worker). Ray reserves `task_memory_bytes` for each task
(Ray's `memory=` resource), so a node never runs more builds at once than its memory holds.

Interruption (Ctrl-C, SIGTERM): Ray is shut down if this call started it (which stops the
running builds; on a Ray the caller owns, our tasks are cancelled instead), batch.json /
batch.csv list the captures finished so far, and the KeyboardInterrupt propagates. Scene folders appear only when complete (pipeline.build_scene
builds in a temp folder and renames it), so every finished scene stays intact and a rerun
resumes where the batch stopped.
"""
from __future__ import annotations

import contextlib
import dataclasses
import logging
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from real2sim.batch.inputs import Capture
from real2sim.batch.job import (JobSettings, build_capture, failed_record, finished_record,
                                one_line, read_complete_scene, skipped_record)
from real2sim.batch.records import summarise, write_batch_records
from real2sim.config import BuildConfig
from real2sim.errors import ConfigError, OutputError
from real2sim.io.atomic import TerminatedError, clean_stale_temps

BACKENDS = ("ray", "processes")
# A default build of a 640x480 capture peaks at 0.70 GB RSS, --fast at 0.65 GB (measured,
# README "Batch builds"); 1.5 GiB leaves room for larger images and more objects.
DEFAULT_TASK_MEMORY_BYTES = int(1.5 * 2**30)
CLIENT_CONNECT_TRIES = 3  # ray:// connections (see _init_ray)
CLIENT_RETRY_WAIT_S = 3.0
WORKER_FAILED_CODE = 1  # a task whose worker died (killed for memory, crashed): no build code
OnRecord = Callable[[dict], None]


@dataclasses.dataclass(frozen=True)
class BatchOptions:
    """How a batch runs (the build itself is the BuildConfig's)."""

    backend: str = "ray"  # "ray" | "processes" (multiprocessing, for comparison)
    workers: int | None = None  # tasks at once; None: the local core count / the cluster's CPUs
    address: str | None = None  # None: a local Ray; "auto" or "ray://HOST:PORT": a cluster
    task_memory_bytes: int = DEFAULT_TASK_MEMORY_BYTES  # Ray memory reserved per task
    overwrite: bool = False  # rebuild captures whose scene is complete too
    depth_scale: float | None = None  # passed to every build (see real2sim build)
    allow_empty: bool = False  # passed to every build


def batch_config(cfg: BuildConfig) -> BuildConfig:
    """`cfg` as a batch task runs it: CoACD in-process (decomposition.workers = 1), since the
    batch already runs one capture per core and a pool process may not start children."""
    return dataclasses.replace(cfg, decomposition=dataclasses.replace(cfg.decomposition,
                                                                      workers=1))


def shared_cache_dir(cfg: BuildConfig) -> str:
    """The one CoACD cache folder of the batch, absolute (workers may run elsewhere)."""
    from real2sim.geometry.decompose import resolve_cache_dir
    return str(resolve_cache_dir(cfg.decomposition).resolve())


def plan_batch(captures: list[Capture], out_root: Path, overwrite: bool
               ) -> tuple[list[dict], list[Capture]]:
    """(records of the captures already complete in OUT, captures still to build)."""
    skipped, todo = [], []
    for capture in captures:
        scene = None if overwrite else read_complete_scene(out_root / capture.name)
        if scene is None:
            todo.append(capture)
        else:
            skipped.append(skipped_record(capture.name, scene))
    return skipped, todo


def _finished_unrecorded(todo: list[Capture], records: list[dict], out_root: Path
                         ) -> list[dict]:
    """Records of scenes that were completed although their task's result was not collected
    (an interruption cancelled the task while its folder was being moved into place)."""
    recorded = {r["name"] for r in records}
    found = []
    for capture in todo:
        scene = None if capture.name in recorded else read_complete_scene(out_root / capture.name)
        if scene is not None:
            found.append(finished_record(capture.name, scene))
    return found


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM ends the batch like Ctrl-C (main thread only; elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_term(signum, frame):
        raise TerminatedError(f"terminated by signal {signum}")

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _init_ray(address: str | None, workers: int | None):
    import ray
    quiet = dict(include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
    if address is None:
        # Results are small dicts: a small object store starts faster and uses no memory.
        ray.init(num_cpus=workers or os.cpu_count() or 1, object_store_memory=256 * 2**20,
                 **quiet)
        return ray
    # A head node started moments ago may fail to start the Ray-client server it hands a new
    # client (RuntimeError "Starting Ray client server failed" through the ray:// proxy), and
    # succeed a few seconds later: ray:// connections are tried CLIENT_CONNECT_TRIES times.
    tries = CLIENT_CONNECT_TRIES if address.startswith("ray://") else 1
    for attempt in range(tries):
        try:
            ray.init(address=address, logging_level=logging.WARNING, log_to_driver=False)
            return ray
        except (ConnectionError, ValueError, RuntimeError) as exc:
            if isinstance(exc, ValueError) or attempt == tries - 1:
                raise ConfigError(
                    f"--address {address}: cannot connect to Ray ({one_line(exc)[:300]}); "
                    "start a cluster with `ray start --head` and pass --address auto or "
                    "HOST:PORT (ray://HOST:PORT also needs grpcio, Ray's client extra), or "
                    "leave --address out for a local Ray") from None
            ray.shutdown()
            time.sleep(CLIENT_RETRY_WAIT_S)
    return ray


def _check_task_memory(ray, task_memory_bytes: int) -> None:
    available = ray.cluster_resources().get("memory", 0.0)
    if task_memory_bytes > available:
        raise ConfigError(
            f"--task-memory {task_memory_bytes / 2**30:.2f} GiB is more than Ray's memory "
            f"({available / 2**30:.2f} GiB): no task could ever start; lower --task-memory")


def run_on_ray(todo: list[Capture], out_root: Path, cfg: BuildConfig, settings: JobSettings,
               options: BatchOptions, on_record: OnRecord) -> int:
    """Build `todo` as Ray tasks, at most `workers` at once; returns the workers used.

    Uses the Ray that is already initialised (and leaves it running), else starts one (local,
    or connects to options.address) and shuts it down before returning or raising."""
    import ray
    started = not ray.is_initialized()
    if started:
        _init_ray(options.address, options.workers)
    pending: dict = {}
    try:
        _check_task_memory(ray, options.task_memory_bytes)
        workers = options.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        task = ray.remote(build_capture).options(
            num_cpus=1, memory=options.task_memory_bytes, max_retries=0)
        queue = list(todo)
        while queue or pending:
            while queue and len(pending) < workers:
                capture = queue.pop(0)
                pending[task.remote(capture, str(out_root), cfg, settings)] = capture
            # A timeout so that Ctrl-C reaches Python at least once a second.
            done, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
            for ref in done:
                capture = pending.pop(ref)
                try:
                    record = ray.get(ref)
                except ray.exceptions.RayError as exc:  # the worker died: no build exit code
                    record = failed_record(capture.name, f"worker failed: {one_line(exc)[:300]}",
                                           WORKER_FAILED_CODE)
                on_record(record)
        return workers
    finally:
        if started:
            # Stops this driver's running tasks: a local Ray ends with its workers, a cluster
            # ends a disconnected driver's tasks. No ray.cancel first: cancelling a task as it
            # finishes aborts the driver in Ray 2.61 ("Tried to complete task that was not
            # pending"), seen in tests/batch.
            ray.shutdown()
        else:
            # The caller's Ray keeps running: stop our tasks (not force: the build gets a
            # KeyboardInterrupt and removes its temp folder).
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref)


def _build_job(args: tuple) -> dict:
    try:
        return build_capture(*args)
    except KeyboardInterrupt:
        # pool.terminate()'s SIGTERM, raised inside the build, which has removed its temp
        # folder: end this worker quietly (SystemExit prints no traceback).
        raise SystemExit(130) from None


def _init_pool_process() -> None:
    # A task is one CPU, as on Ray (which sets OMP_NUM_THREADS from num_cpus itself): without
    # this each CoACD (and torch) would use every core. A value the user exported wins.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    # The parent handles Ctrl-C and terminates the pool; a build stopped by that SIGTERM
    # removes its temp folder (real2sim.io.atomic).
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_on_processes(todo: list[Capture], out_root: Path, cfg: BuildConfig,
                     settings: JobSettings, options: BatchOptions, on_record: OnRecord) -> int:
    """Build `todo` in a plain multiprocessing pool of `workers` spawned processes."""
    workers = options.workers or os.cpu_count() or 1
    pool = multiprocessing.get_context("spawn").Pool(workers, initializer=_init_pool_process)
    try:
        jobs = [(capture, str(out_root), cfg, settings) for capture in todo]
        for record in pool.imap_unordered(_build_job, jobs):
            on_record(record)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
    return workers


def run_batch(captures: list[Capture], out_root: str | Path, cfg: BuildConfig,
              options: BatchOptions = BatchOptions(),
              on_start: Callable[[int, list[dict]], None] | None = None,
              on_record: OnRecord | None = None) -> dict:
    """Build every capture into OUT/<name>/ and write OUT/batch.json and OUT/batch.csv.

    on_start(n_to_build, skipped_records) is called before the first build, on_record(record)
    after each. Returns batch.json's summary. A capture's failure is a record, not an
    exception; ConfigError/OutputError for a bad option or OUT."""
    if options.backend not in BACKENDS:
        raise ConfigError(f"unknown batch backend '{options.backend}'; choose one of: "
                          f"{', '.join(BACKENDS)}")
    if options.workers is not None and options.workers < 1:
        raise ConfigError(f"--workers {options.workers}: need at least 1")
    out_root = Path(out_root).expanduser().resolve()
    if out_root.exists() and not out_root.is_dir():
        raise OutputError(f"{out_root} is a file; --out must be a folder")
    out_root.mkdir(parents=True, exist_ok=True)
    local = options.backend == "processes" or options.address is None
    if local:
        clean_stale_temps(out_root)  # temp folders of an earlier batch that was killed
    cfg = batch_config(cfg)
    settings = JobSettings(cache_dir=shared_cache_dir(cfg), depth_scale=options.depth_scale,
                           allow_empty=options.allow_empty)
    records, todo = plan_batch(captures, out_root, options.overwrite)
    skipped_count = len(records)
    if on_start:
        on_start(len(todo), list(records))

    def record_one(record: dict) -> None:
        records.append(record)
        if on_record:
            on_record(record)

    start = time.perf_counter()
    run = run_on_ray if options.backend == "ray" else run_on_processes
    workers = options.workers or 0

    def write(interrupted: bool) -> dict:
        summary = summarise(records, total=len(captures), wall_s=time.perf_counter() - start,
                            interrupted=interrupted, backend=options.backend, workers=workers)
        write_batch_records(out_root, records, summary)
        return summary

    try:
        with _sigterm_as_interrupt():
            if todo:
                workers = run(todo, out_root, cfg, settings, options, record_one)
    except BaseException as exc:
        if local:
            clean_stale_temps(out_root)  # the cancelled builds' temp folders
        if not options.overwrite:  # with it, a complete folder may be the old scene
            records += _finished_unrecorded(todo, records, out_root)
        # Ctrl-C, SIGTERM, or Ray failing mid-batch: keep the record of what finished (an
        # error before the first build, e.g. a bad --task-memory, writes nothing).
        if isinstance(exc, KeyboardInterrupt) or len(records) > skipped_count:
            write(interrupted=True)
        raise
    return write(interrupted=False)
