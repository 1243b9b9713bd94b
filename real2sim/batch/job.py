"""One capture of a batch: the same build as `real2sim build`, returned as a record.

`build_capture` is the task a Ray worker or a pool process runs. It never raises for the
capture's own failure: a Real2SimError becomes a "failed" record with the error's one line
and the exit code `real2sim build` would have given; only an interruption propagates.
"""
from __future__ import annotations

import contextlib
import json
import os
import resource
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from real2sim.batch.inputs import Capture
from real2sim.config import BuildConfig
from real2sim.errors import Real2SimError

INTERNAL_ERROR_CODE = 1  # what `real2sim build` exits with on a bug of ours


@dataclass(frozen=True)
class JobSettings:
    """What every capture of a batch shares besides the BuildConfig."""

    cache_dir: str  # the CoACD cache all workers read and fill (an absolute path)
    depth_scale: float | None = None  # metres per depth unit; None: camera file or config
    allow_empty: bool = False  # write the table-only scene when no object is found


def one_line(message: str) -> str:
    """An error message on one line, the way the CLI prints it."""
    return "; ".join(line.strip() for line in str(message).splitlines() if line.strip())


def read_complete_scene(scene_dir: Path) -> dict | None:
    """scene.json of a finished scene folder, or None when the folder is not a complete
    scene. `build_scene` renames a finished temp folder into place, so a folder with a
    readable scene.json and its scene.xml is complete."""
    try:
        scene = json.loads((scene_dir / "scene.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(scene, dict) or not isinstance(scene.get("objects"), list):
        return None
    return scene if (scene_dir / "scene.xml").is_file() else None


def validation_result(scene: dict) -> str:
    """'passed' or 'failed', from scene.json's validation."""
    return "passed" if scene.get("validation", {}).get("passed") else "failed"


def _peak_rss_mib() -> float:
    # ru_maxrss is in KiB on Linux: this worker process's peak so far.
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)


def make_record(name: str, status: str, *, objects: int | None = None,
                validation: str | None = None, time_s: float | None = 0.0, error: str = "",
                exit_code: int = 0, peak_rss_mib: float | None = None) -> dict:
    """One row of batch.json / batch.csv (records.RECORD_FIELDS, in that order)."""
    return {"name": name, "status": status, "objects": objects, "validation": validation,
            "time_s": None if time_s is None else round(time_s, 2), "error": error, "exit_code": exit_code,
            "peak_rss_mib": peak_rss_mib}


def skipped_record(name: str, scene: dict) -> dict:
    """The record of a capture whose scene folder is already complete."""
    return make_record(name, "skipped", objects=len(scene["objects"]),
                       validation=validation_result(scene))


def finished_record(name: str, scene: dict) -> dict:
    """The record of a scene this run completed whose task result never arrived (it was
    cancelled by an interruption after its folder was already in place); time unknown."""
    return make_record(name, "ok", objects=len(scene["objects"]),
                       validation=validation_result(scene), time_s=None)


def failed_record(name: str, error: str, exit_code: int, time_s: float = 0.0) -> dict:
    return make_record(name, "failed", time_s=time_s, error=one_line(error),
                       exit_code=exit_code, peak_rss_mib=None)


@contextlib.contextmanager
def _cache_dir_env(cache_dir: str) -> Iterator[None]:
    """REAL2SIM_CACHE_DIR (read by resolve_cache_dir) set to the batch's cache during the
    build: the config's cache_dir stays "" so scene.json equals `real2sim build`'s."""
    previous = os.environ.get("REAL2SIM_CACHE_DIR")
    os.environ["REAL2SIM_CACHE_DIR"] = cache_dir
    try:
        yield
    finally:
        if previous is None:
            del os.environ["REAL2SIM_CACHE_DIR"]
        else:
            os.environ["REAL2SIM_CACHE_DIR"] = previous


def build_capture(capture: Capture, out_root: str, cfg: BuildConfig,
                  settings: JobSettings) -> dict:
    """Build `capture` into OUT/<name>/ exactly as `real2sim build --out OUT/<name>` would
    (atomically: the folder appears complete or not at all) and return its record."""
    from real2sim.pipeline import build_scene

    start = time.perf_counter()
    target = Path(out_root) / capture.name
    try:
        with _cache_dir_env(settings.cache_dir):
            # overwrite: a folder here is not a complete scene (the runner skips those), so
            # replacing it loses nothing.
            result = build_scene(Path(capture.color), Path(capture.depth), target, cfg,
                                 camera=capture.camera, extrinsics=capture.extrinsics,
                                 depth_scale=settings.depth_scale, overwrite=True,
                                 allow_empty=settings.allow_empty)
    except Real2SimError as exc:
        return failed_record(capture.name, str(exc), exc.exit_code, time.perf_counter() - start)
    except Exception as exc:  # a bug of ours: recorded like the CLI's one-line internal error
        return failed_record(capture.name, f"internal error ({type(exc).__name__}: {exc})",
                             INTERNAL_ERROR_CODE, time.perf_counter() - start)
    return make_record(capture.name, "ok", objects=len(result.scene["objects"]),
                       validation=validation_result(result.scene),
                       time_s=time.perf_counter() - start, peak_rss_mib=_peak_rss_mib())
