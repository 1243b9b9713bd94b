"""Convex decomposition of watertight meshes with CoACD, cached on disk, parallel over objects.

Flags returned next to the parts:
  "hull_fallback": CoACD failed or gave nothing usable; the one part is the mesh's convex hull.

Vertex cap: every part is re-hulled and, above cfg.max_ch_vertex vertices, reduced to a
farthest-point subset (whatever cfg.decimate says): CoACD's own decimation lost 8 % of a
cylinder's volume at 64 vertices, the farthest-point subset 2 %, and < 0.1 % at 128.
real_metric (CoACD >= 1.0.9) makes `threshold` a distance in metres instead of a fraction of
the normalised bounding box; measured worse for boxes (docs/decomposition.md), so off.

Parts are deterministic: CoACD's seed comes from the config, vertices are rounded to
VERTEX_ROUND_M and parts are sorted by centroid, so the same mesh and config give the same
arrays (and the cache gives back exactly what a fresh run would).

Pool workers run CoACD only (numpy arrays in, CoACD's raw parts out); hulls, sorting and the
cache stay in the calling process. A worker therefore imports numpy and coacd and nothing else
of weight: trimesh (scipy, networkx) is imported inside the functions that use it, and open3d
not at all, which saves each worker ~1 s of CPU on a machine where perception is running.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import atexit
import os
import tempfile
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
import multiprocessing
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from real2sim.config import DecompositionConfig
from real2sim.native import load_coacd
from real2sim.errors import ConfigError, GeometryError

if TYPE_CHECKING:
    import trimesh

VERTEX_ROUND_M = 1e-7  # parts' vertices are rounded to this, metres
CACHE_FORMAT = 1  # bump when the stored arrays change meaning
MIN_HULL_VOLUME_M3 = 1e-12  # a hull below this is flat for MuJoCo's purposes
HULL_FALLBACK = "hull_fallback"
# Only these fields change CoACD's result; workers/cache_dir must not change the cache key.
_NOT_IN_KEY = ("workers", "cache_dir", "single_hull_fill")


def check_decomposition_config(cfg: DecompositionConfig) -> None:
    """Raise ConfigError for values CoACD would silently misread."""
    choices = {"preprocess_mode": ("auto", "on", "off"), "apx_mode": ("ch", "box")}
    for key, valid in choices.items():
        if getattr(cfg, key) not in valid:
            raise ConfigError(f"decomposition.{key} = {getattr(cfg, key)!r}; valid: "
                              f"{', '.join(valid)}")
    if not cfg.threshold > 0:
        raise ConfigError(f"decomposition.threshold = {cfg.threshold} must be > 0 "
                          "(e.g. 0.05 relative, or metres with real_metric = true)")
    if cfg.max_ch_vertex < 4:
        raise ConfigError(f"decomposition.max_ch_vertex = {cfg.max_ch_vertex} must be >= 4")
    if cfg.workers < 1:
        raise ConfigError(f"decomposition.workers = {cfg.workers} must be >= 1")
    if not cfg.single_hull_fill > 0:
        raise ConfigError(f"decomposition.single_hull_fill = {cfg.single_hull_fill} must be > 0 "
                          "(e.g. 0.97; 1.0 or more always runs CoACD)")


def coacd_arguments(cfg: DecompositionConfig) -> dict:
    """Keyword arguments of coacd.run_coacd taken one to one from `cfg`."""
    args = dataclasses.asdict(cfg)
    for key in _NOT_IN_KEY:
        args.pop(key)
    return args


def resolve_cache_dir(cfg: DecompositionConfig) -> Path:
    """cfg.cache_dir, else $REAL2SIM_CACHE_DIR, else $XDG_CACHE_HOME/real2sim/coacd,
    else ~/.cache/real2sim/coacd."""
    if cfg.cache_dir:
        return Path(cfg.cache_dir).expanduser()
    if os.environ.get("REAL2SIM_CACHE_DIR"):
        return Path(os.environ["REAL2SIM_CACHE_DIR"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "real2sim" / "coacd"


def cache_key(mesh: trimesh.Trimesh, cfg: DecompositionConfig) -> str:
    """sha256 of the mesh's vertex and face bytes plus the CoACD arguments as JSON."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, np.int64).tobytes())
    h.update(json.dumps({"args": coacd_arguments(cfg), "format": CACHE_FORMAT,
                         "round_m": VERTEX_ROUND_M}, sort_keys=True).encode())
    return h.hexdigest()


def load_cached(path: Path) -> list[trimesh.Trimesh] | None:
    """Parts stored at `path`, or None when absent or unreadable (then recomputed)."""
    import trimesh  # local: see the module docstring (pool workers)
    try:
        with np.load(path) as data:
            count = int(data["count"])
            return [trimesh.Trimesh(data[f"v{i}"], data[f"f{i}"], process=False)
                    for i in range(count)]
    except (OSError, KeyError, ValueError):
        return None


def store_cached(path: Path, parts: list[trimesh.Trimesh]) -> None:
    """Write parts to `path` atomically (temp file in the same folder, then os.replace)."""
    arrays = {"count": np.array(len(parts))}
    for i, part in enumerate(parts):
        arrays[f"v{i}"] = np.asarray(part.vertices, np.float64)
        arrays[f"f{i}"] = np.asarray(part.faces, np.int64)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, **arrays)
        os.replace(tmp, path)
    except OSError:
        # A read-only or full cache only costs time later; never fail a build over it.
        try:
            os.unlink(tmp)
        except (OSError, UnboundLocalError):
            pass


def run_coacd(vertices: np.ndarray, faces: np.ndarray, args: dict,
              with_open3d: bool = True) -> list[tuple]:
    """Raw CoACD call: vertices (V, 3) float64, faces (F, 3) int -> [(verts, faces), ...].
    with_open3d: False only in a pool worker (native.load_coacd)."""
    coacd = load_coacd(with_open3d)
    mesh = coacd.Mesh(np.ascontiguousarray(vertices, np.float64),
                      np.ascontiguousarray(faces, np.int32))
    return coacd.run_coacd(mesh, **args)


def to_valid_hull(points: np.ndarray, max_vertices: int) -> trimesh.Trimesh | None:
    """Convex hull of points (N, 3) with at most `max_vertices` vertices, rounded to
    VERTEX_ROUND_M; None when fewer than 4 non-coplanar points remain."""
    import trimesh  # local: see the module docstring (pool workers)
    points = np.unique(np.round(np.asarray(points, float) / VERTEX_ROUND_M) * VERTEX_ROUND_M,
                       axis=0)
    if len(points) < 4 or np.linalg.matrix_rank(points - points.mean(0), tol=1e-9) < 3:
        return None
    try:
        hull = trimesh.convex.convex_hull(points)
    except Exception:  # qhull raises QhullError for (near-)flat input
        return None
    if len(hull.vertices) > max_vertices:
        hull = trimesh.convex.convex_hull(farthest_points(hull.vertices, max_vertices))
    hull.vertices = np.round(hull.vertices / VERTEX_ROUND_M) * VERTEX_ROUND_M
    if len(hull.vertices) < 4 or not hull.volume > MIN_HULL_VOLUME_M3:
        return None
    return hull


def farthest_points(points: np.ndarray, count: int) -> np.ndarray:
    """Deterministic farthest-point subset (count, 3) of points (N, 3), starting at the point
    farthest from the centroid; keeps the hull's extremes so its shape changes least."""
    chosen = [int(np.argmax(np.linalg.norm(points - points.mean(0), axis=1)))]
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    while len(chosen) < count:
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(points - points[nxt], axis=1))
    return points[np.sort(chosen)]


def sort_parts(parts: list[trimesh.Trimesh]) -> list[trimesh.Trimesh]:
    """Parts ordered by centroid (x, then y, then z) rounded to a micrometre."""
    return sorted(parts, key=lambda p: tuple(np.round(p.vertices.mean(0), 6)) + (len(p.vertices),))


def parts_from_coacd(raw: list[tuple], max_vertices: int) -> list[trimesh.Trimesh]:
    """Valid, capped, sorted hulls from CoACD's raw output; degenerate pieces dropped."""
    hulls = [to_valid_hull(v, max_vertices) for v, _ in raw if len(v) >= 4]
    return sort_parts([h for h in hulls if h is not None])


def hull_fallback(mesh: trimesh.Trimesh, max_vertices: int, name: str) -> list[trimesh.Trimesh]:
    """The mesh's convex hull as the single part; GeometryError when even that is flat."""
    hull = to_valid_hull(mesh.vertices, max_vertices)
    if hull is None:
        raise GeometryError(
            f"{name}: neither CoACD nor the convex hull gives a solid part (the mesh is flat or "
            "has < 4 vertices); check the object's occupancy grid")
    return [hull]


def finish_decomposition(raw: list[tuple] | None, mesh: trimesh.Trimesh,
                         cfg: DecompositionConfig, name: str = "object"
                         ) -> tuple[list[trimesh.Trimesh], list[str]]:
    """CoACD's raw output for `mesh` (None when CoACD failed) -> its parts and flags; the
    hull fallback, flagged, when nothing usable is left."""
    try:
        parts = [] if raw is None else parts_from_coacd(raw, cfg.max_ch_vertex)
    except Exception:  # raw parts that no hull can be made of, as run_coacd's own failures
        parts = []
    if parts:
        return parts, []
    return hull_fallback(mesh, cfg.max_ch_vertex, name), [HULL_FALLBACK]


def decompose_uncached(mesh: trimesh.Trimesh, cfg: DecompositionConfig,
                       name: str = "object") -> tuple[list[trimesh.Trimesh], list[str]]:
    """CoACD on `mesh` without the cache; falls back to the hull and flags it."""
    try:
        raw = run_coacd(mesh.vertices, mesh.faces, coacd_arguments(cfg))
    except Exception:  # CoACD's failures are C++ assertions surfacing as many types
        raw = None
    return finish_decomposition(raw, mesh, cfg, name)


def decompose_convex(mesh: trimesh.Trimesh, cfg: DecompositionConfig,
                     name: str = "object") -> tuple[list[trimesh.Trimesh], list[str]]:
    """Convex parts of a watertight mesh (body frame, metres) and flags.

    Each part is a convex hull with 4..cfg.max_ch_vertex vertices and positive volume.
    Results are cached by content hash in resolve_cache_dir(cfg); hull fallbacks are not
    cached (a later run with another config or CoACD version may succeed).
    """
    check_decomposition_config(cfg)
    path = resolve_cache_dir(cfg) / f"{cache_key(mesh, cfg)}.npz"
    cached = load_cached(path)
    if cached:
        return cached, []
    parts, flags = decompose_uncached(mesh, cfg, name)
    if not flags:
        store_cached(path, parts)
    return parts, flags


def _worker_init(threads: int) -> None:
    # Each worker gets its share of the cores: CoACD's OpenMP would otherwise oversubscribe.
    os.environ.setdefault("OMP_NUM_THREADS", str(threads))


def _warm_up() -> bool:
    load_coacd(with_open3d=False)  # the import is the slow part of a worker's start
    return True


# One pool per process, started early (start_decomposition_pool) so its workers import CoACD
# while perception runs, and reused by later builds of the same process.
_POOL: dict = {}
# In-process (workers <= 1), CoACD runs on threads: it releases the GIL, so two calls on two
# threads take 0.61x the time of two in a row on 2 cores, and the caller meshes the next
# object meanwhile; its parts are the same arrays as a call alone (tests/geometry). No worker
# to start, but no crash isolation either (a CoACD abort ends the process, as it did here).
IN_PROCESS_THREADS = 2
_THREADS: dict = {}


def start_decomposition_pool(cfg: DecompositionConfig) -> ProcessPoolExecutor | None:
    """The process pool decompose_many uses (None when cfg.workers <= 1), started now if it is
    not running yet. Call it before slow work that does not need the cores fully."""
    if cfg.workers <= 1:
        return None
    key = cfg.workers
    pool = _POOL.get(key)
    if pool is None:
        threads = max(1, (os.cpu_count() or 1) // cfg.workers)
        pool = ProcessPoolExecutor(max_workers=cfg.workers,
                                   mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_worker_init, initargs=(threads,))
        for _ in range(cfg.workers):
            pool.submit(_warm_up)
        _POOL[key] = pool
        atexit.register(pool.shutdown, wait=False, cancel_futures=True)
    return pool


def _discard_pool(cfg: DecompositionConfig) -> None:
    pool = _POOL.pop(cfg.workers, None)
    if pool is not None:
        pool.shutdown(wait=False, cancel_futures=True)


def _coacd_raw(vertices: np.ndarray, faces: np.ndarray, args: dict,
               with_open3d: bool = True) -> list[tuple] | None:
    """CoACD's raw parts of (V, 3) vertices and (F, 3) faces as plain arrays, None when CoACD
    fails (the caller makes the hull fallback): the in-process threads' entry point."""
    try:
        return [(np.asarray(v), np.asarray(f))
                for v, f in run_coacd(vertices, faces, args, with_open3d)]
    except Exception:  # CoACD's failures are C++ assertions surfacing as many types
        return None


def _coacd_in_worker(vertices: np.ndarray, faces: np.ndarray, args: dict) -> list[tuple] | None:
    """Process-pool entry point: _coacd_raw without open3d (a worker never loads it)."""
    return _coacd_raw(vertices, faces, args, with_open3d=False)


def in_process_threads() -> int:
    """CoACD threads of an in-process decomposition (cfg.workers <= 1): 2 on a machine with 2+
    cores, 1 where OMP_NUM_THREADS=1 (a one-CPU task, as Ray runs `real2sim batch`'s)."""
    if os.environ.get("OMP_NUM_THREADS", "").strip() == "1":
        return 1
    return max(1, min(IN_PROCESS_THREADS, os.cpu_count() or 1))


def _thread_pool() -> ThreadPoolExecutor:
    count = in_process_threads()
    pool = _THREADS.get(count)
    if pool is None:
        pool = _THREADS[count] = ThreadPoolExecutor(count, thread_name_prefix="real2sim-coacd")
    return pool


def single_hull(mesh: trimesh.Trimesh, cfg: DecompositionConfig) -> list | None:
    """[the mesh's convex hull] when the mesh fills at least cfg.single_hull_fill of it (a
    box, a can, a completed convex shape), else None: CoACD is not needed."""
    if cfg.single_hull_fill >= 1.0 or not mesh.is_volume:
        return None
    if mesh.volume < cfg.single_hull_fill * mesh.convex_hull.volume:
        return None
    hull = to_valid_hull(mesh.vertices, cfg.max_ch_vertex)
    return None if hull is None else [hull]


class DecompositionBatch:
    """decompose_convex of meshes added one at a time, results in the order added.

    A nearly convex mesh is its own hull (single_hull) and a cache hit is served at once; any
    other mesh goes to the pool as soon as it is added (cfg.workers > 1), or to this process's
    CoACD threads (workers = 1), so CoACD runs while the caller meshes and fits the next. A
    crashed worker gives that object the hull fallback instead of failing the scene; a pool
    found broken when a mesh is added (a worker killed since the last build) is started anew.
    """

    def __init__(self, cfg: DecompositionConfig):
        check_decomposition_config(cfg)
        self.cfg = cfg
        self._args = coacd_arguments(cfg)
        # (mesh, name, result or None, future or None, its cache file or None)
        self._items: list[tuple] = []

    def add(self, mesh: trimesh.Trimesh, name: str = "object") -> None:
        single = single_hull(mesh, self.cfg)
        if single is not None:
            self._items.append((mesh, name, (single, []), None, None))
            return
        path = resolve_cache_dir(self.cfg) / f"{cache_key(mesh, self.cfg)}.npz"
        cached = load_cached(path)
        if cached:
            self._items.append((mesh, name, (cached, []), None, None))
        else:
            self._items.append((mesh, name, None, self._submit(mesh), path))

    def add_parts(self, mesh: trimesh.Trimesh, name: str, parts: list[trimesh.Trimesh],
                  flags: list[str]) -> None:
        """Parts made without CoACD (geometry/shell.py), given back in turn by results()."""
        self._items.append((mesh, name, (parts, flags), None, None))

    def _submit(self, mesh: trimesh.Trimesh):
        if self.cfg.workers <= 1:
            return _thread_pool().submit(_coacd_raw, np.asarray(mesh.vertices),
                                         np.asarray(mesh.faces), self._args)
        job = (_coacd_in_worker, np.asarray(mesh.vertices), np.asarray(mesh.faces), self._args)
        try:
            return start_decomposition_pool(self.cfg).submit(*job)
        except BrokenProcessPool:  # a worker died after the last build (e.g. killed)
            _discard_pool(self.cfg)
            return start_decomposition_pool(self.cfg).submit(*job)

    def cancel(self) -> None:
        """Drop the jobs not started yet (the caller failed: the pool serves later builds)."""
        for _, _, _, future, _ in self._items:
            if future is not None:
                future.cancel()

    def results(self) -> list[tuple[list[trimesh.Trimesh], list[str]]]:
        """(parts, flags) per mesh in the order added; waits for the pool's jobs."""
        out, broken = [], False
        for mesh, name, result, future, path in self._items:
            if future is not None:
                try:
                    raw = future.result()
                except (BrokenProcessPool, OSError, RuntimeError):
                    broken = True
                    out.append((hull_fallback(mesh, self.cfg.max_ch_vertex, name),
                                [HULL_FALLBACK]))
                    continue
                result = finish_decomposition(raw, mesh, self.cfg, name)
                if not result[1]:
                    store_cached(path, result[0])
            out.append(result)
        if broken:
            _discard_pool(self.cfg)  # the next build starts a fresh one
        return out


def decompose_many(meshes: list[trimesh.Trimesh], cfg: DecompositionConfig,
                   names: list[str] | None = None
                   ) -> list[tuple[list[trimesh.Trimesh], list[str]]]:
    """decompose_convex for each mesh, cfg.workers spawned processes at a time
    (DecompositionBatch); (parts, flags) per mesh in input order."""
    batch = DecompositionBatch(cfg)
    names = names or [f"object_{i:02d}" for i in range(len(meshes))]
    for mesh, name in zip(meshes, names):
        batch.add(mesh, name)
    return batch.results()
