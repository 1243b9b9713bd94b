"""Write a synthetic data set (format version 1, docs/data_format.md).

Each scene depends only on (seed, scene index): its random streams are children of
SeedSequence([seed, index]), so scenes are independent, run in any order on any worker and
the same seed gives byte-identical files. The data set is written into a hidden sibling
folder and renamed into place only when complete, so a crash never leaves a half data set.
"""
from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from PIL import Image

from real2sim.errors import ConfigError, OutputError
from real2sim.synth.config import SynthConfig
from real2sim.synth.dataset import FORMAT_NAME, FORMAT_VERSION
from real2sim.synth.drop import drop_objects
from real2sim.synth.noise import corrupt_depth
from real2sim.synth.render import (SceneRaycaster, make_intrinsics, sample_cameras,
                                   sample_object_colors)
from real2sim.synth.shapes import list_mesh_files, sample_shape

ProgressFn = Callable[[int, int], None]
_NUMBER_LIST = re.compile(r"\[\s*(-?[0-9][-0-9.eE+]*(?:,\s*-?[0-9][-0-9.eE+]*)*)\s*\]")
_STREAMS = ("objects", "drop", "colors", "cameras", "wood", "render", "noise")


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
    if cfg.meshes_dir:
        list_mesh_files(cfg.meshes_dir)  # fail before starting workers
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
            "scenes": n_scenes, "views": n_views, "config": cfg.to_dict()}
    _write_json(tmp / "dataset.json", info)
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


def scene_streams(seed: int, index: int) -> dict[str, np.random.SeedSequence]:
    """The independent random streams of scene `index`, keyed by purpose."""
    return {name: np.random.SeedSequence([int(seed), int(index)], spawn_key=(k,))
            for k, name in enumerate(_STREAMS)}


def generate_scene(scene_dir: Path, seed: int, index: int, n_views: int,
                   cfg: SynthConfig) -> dict:
    """Build, drop, render and write one scene folder; returns a small summary dict."""
    streams = scene_streams(seed, index)
    rng_objects = np.random.default_rng(streams["objects"])
    library = list_mesh_files(cfg.meshes_dir) if cfg.meshes_dir else []
    n_objects = int(rng_objects.integers(cfg.min_objects, cfg.max_objects + 1))
    shapes = [sample_shape(rng_objects, cfg.shape_families, library, cfg.mesh_fraction,
                           cfg.mesh_max_faces) for _ in range(n_objects)]
    drop = drop_objects(shapes, np.random.default_rng(streams["drop"]), cfg)
    shapes = [shapes[i] for i in drop.kept]
    colors = sample_object_colors(np.random.default_rng(streams["colors"]), len(shapes))
    meshes_world = [s.mesh.copy().apply_transform(p)
                    for s, p in zip(shapes, drop.world_from_object)]
    raycaster = SceneRaycaster(meshes_world, colors, cfg,
                               wood_seed=int(streams["wood"].generate_state(1)[0]))
    cameras = sample_cameras(np.random.default_rng(streams["cameras"]), n_views, cfg)
    intrinsics = make_intrinsics(cfg)

    (scene_dir / "meshes").mkdir(parents=True)
    objects = []
    for k, (shape, pose) in enumerate(zip(shapes, drop.world_from_object)):
        name = f"object_{k:02d}"
        write_obj(scene_dir / "meshes" / f"{name}.obj", shape.mesh.vertices, shape.mesh.faces)
        objects.append({"name": name, "kind": shape.kind, "mesh": f"meshes/{name}.obj",
                        "world_from_object": _round_matrix(pose), "symmetry": shape.symmetry,
                        "color": [int(c) for c in colors[k]]})
    _write_json(scene_dir / "scene.json", {
        "objects": objects,
        "table": {"size": [float(v) for v in cfg.table_size_m], "top_z": 0.0},
        "seed": [int(seed), int(index)], "settle_s": round(drop.settle_s, 4),
        "at_rest": drop.at_rest})
    render_rng = np.random.default_rng(streams["render"])
    for v, world_from_cam in enumerate(cameras):
        view = raycaster.render(world_from_cam, intrinsics, render_rng)
        noise_seed = np.random.SeedSequence(streams["noise"].entropy,
                                            spawn_key=(*streams["noise"].spawn_key, v))
        depth_m = corrupt_depth(view.depth_m, intrinsics.fx, noise_seed, cfg)
        write_view(scene_dir / f"view_{v:02d}", view.color, depth_m, view.masks, intrinsics,
                   world_from_cam, cfg.png_compress_level, n_objects=len(shapes))
    return {"scene": scene_dir.name, "objects": len(shapes), "settle_s": drop.settle_s}


def write_view(view_dir: Path, color: np.ndarray, depth_m: np.ndarray, masks: np.ndarray,
               intrinsics, world_from_cam: np.ndarray, compress_level: int,
               n_objects: int) -> None:
    """Write color.png (RGB), depth.png (uint16 mm), masks.png (uint8) and camera.json."""
    view_dir.mkdir(parents=True, exist_ok=True)
    depth_mm = np.clip(np.round(depth_m * 1000.0), 0, 65535).astype(np.uint16)
    Image.fromarray(color, mode="RGB").save(view_dir / "color.png", compress_level=compress_level)
    Image.fromarray(depth_mm).save(view_dir / "depth.png", compress_level=compress_level)
    Image.fromarray(masks.astype(np.uint8), mode="L").save(view_dir / "masks.png",
                                                           compress_level=compress_level)
    visible = np.bincount(masks.ravel(), minlength=n_objects + 1)[1:n_objects + 1]
    _write_json(view_dir / "camera.json", {
        "fx": round(float(intrinsics.fx), 6), "fy": round(float(intrinsics.fy), 6),
        "cx": round(float(intrinsics.cx), 6), "cy": round(float(intrinsics.cy), 6),
        "width": int(intrinsics.width), "height": int(intrinsics.height), "depth_scale": 0.001,
        "world_from_camera": _round_matrix(world_from_cam),
        "visible_pixels": [int(n) for n in visible]})


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Plain OBJ, 6 decimals (1 um), 1-based faces; fixed format so bytes are reproducible."""
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in np.asarray(vertices)]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces)]
    path.write_text("\n".join(lines) + "\n")


def _round_matrix(matrix: np.ndarray) -> list[list[float]]:
    # 1e-9 keeps metres/rotations exact enough and the text stable; +0.0 folds -0.0
    return [[round(float(v), 9) + 0.0 for v in row] for row in np.asarray(matrix)]


def _write_json(path: Path, data: dict) -> None:
    path.write_text(format_json(data))


def format_json(data: dict) -> str:
    """Sorted-key JSON, indented, with lists of plain numbers on one line (matrix rows)."""
    text = json.dumps(data, indent=1, sort_keys=True)
    return _NUMBER_LIST.sub(lambda m: "[" + ", ".join(
        v.strip() for v in m.group(1).split(",")) + "]", text) + "\n"


def _init_worker() -> None:
    # each worker is single-threaded: the pool is the parallelism
    os.environ.setdefault("OMP_NUM_THREADS", "1")
