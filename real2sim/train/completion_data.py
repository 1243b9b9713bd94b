"""Per-object training samples for the carving-conditioned completion net (model/completion.py).

One sample per (scene, view, visible object) of a synth data set (read with synth.dataset only):
the object's pixels, their table-frame points, the geometric backend's box and carving
resampled into the object's canonical cube, and occupancy labels of the true mesh at query
points (uniform in an enlarged cube, and near the surface), computed once and cached per
object in out_dir/cache/scene_XXXXX.npz. Which pixels (LabelConfig.pixels): "truth", each
object's ground-truth mask in the ground-truth table frame, carved by
perception.geometric.carve_object; or "segmentation", what a build gives the net: the
geometric segmentation's objects (perceive_geometric with its fitted table, raised boxes and
carvings) that match a true object (mask IoU >= MATCH_IOU), labelled by that object's mesh,
so pixels bled from a neighbour or lost to it are in the inputs as they are at build time.

Letters: P cached points per object, G_c carved-grid cells per edge, Q query points.
"""
from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from real2sim.config import PerceptionConfig
from real2sim.errors import ConfigError, DataError, PerceptionError
from real2sim.model.completion import CompletionConfig
from real2sim.native import load_open3d, raycasting_scene
from real2sim.model.completion_io import carving_in_cube, cube_edge
from real2sim.perception.backproject import backproject_depth
from real2sim.perception.denoise import remove_outliers
from real2sim.perception.geometric import carve_object, perceive_geometric
from real2sim.synth.dataset import load_dataset
from real2sim.transforms import transform_points
from real2sim.types import OrientedBox, RGBDFrame, TablePlane

o3d = load_open3d()  # open3d without its visualisation stack (real2sim/native.py)

CACHE_VERSION = 1
CACHED_POINTS = 1024  # P observed points kept per object (sampled each step down to N)
UNIFORM_EXTENT = 1.25  # uniform queries fill [-1.25, 1.25]^3 of the cube (refit boxes move)
MIN_OBJECT_POINTS = 60  # objects with fewer clean pixels in a view are skipped there
PIXEL_SOURCES = ("truth", "segmentation")  # LabelConfig.pixels (module docstring)
MATCH_IOU = 0.5  # a segmented object is a true object's sample at this mask IoU or more
# the PerceptionConfig fields a sample depends on (denoising and carving); the cache key
CACHED_PERCEPTION_FIELDS = ("voxel_size_m", "outlier_neighbours", "outlier_std_ratio",
                            "above_table_min_m", "completion_voxel_m", "mirror_symmetry")


@dataclass(frozen=True)
class LabelConfig:
    uniform_queries: int = 2048  # Q_u labelled points uniform in the enlarged cube
    surface_queries: int = 2048  # Q_s labelled points near the true surface
    surface_noise: float = 0.02  # their offset std, as a share of the cube edge
    min_surface_noise_m: float = 0.002  # and at least this, metres
    max_scenes: int = 0  # first this many scenes of the data set (0 = all)
    seed: int = 0  # query sampling seed
    pixels: str = "truth"  # "truth" | "segmentation": whose pixels a sample holds (docstring)


@dataclass
class ObjectSamples:
    """All cached samples, stacked (K samples). points (K, P, 3) table metres; colors (K, P, 3)
    in [0, 1]; center (K, 3), rotation (K, 3, 3), extents (K, 3): the geometric boxes; carved
    (K, G_c^3) uint8 0..255 in the box cubes; queries (K, Q, 3) float16 canonical in the box
    cubes (uniform first, then near-surface); labels (K, Q) bool; scene (K,) int index;
    layout (K,) str; split (K,) str of the object's mesh."""

    points: np.ndarray
    colors: np.ndarray
    center: np.ndarray
    rotation: np.ndarray
    extents: np.ndarray
    carved: np.ndarray
    queries: np.ndarray
    labels: np.ndarray
    scene: np.ndarray
    layout: np.ndarray
    split: np.ndarray

    def __len__(self) -> int:
        return len(self.scene)

    def subset(self, index: np.ndarray) -> "ObjectSamples":
        return ObjectSamples(**{f.name: getattr(self, f.name)[index]
                                for f in dataclasses.fields(self)})


def gt_table(world_from_cam: np.ndarray) -> TablePlane:
    """The ground-truth table (z = 0 of the data set's world) as a TablePlane."""
    cam_from_world = np.linalg.inv(world_from_cam)
    normal_cam = cam_from_world[:3, :3] @ np.array([0.0, 0.0, 1.0])
    origin_cam = cam_from_world[:3, 3]
    plane = np.r_[normal_cam, -float(normal_cam @ origin_cam)]
    return TablePlane(table_from_cam=world_from_cam, extent_table=(-0.5, 0.5, -0.4, 0.4),
                      plane_cam=plane, inlier_count=0)


def label_queries(mesh_table, box: OrientedBox, cfg: CompletionConfig, labels: LabelConfig,
                  rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Queries (Q, 3) canonical in the box's cube and their inside labels (Q,) bool for a
    watertight table-frame trimesh (open3d's ray-parity occupancy)."""
    size = cube_edge(box.extents, cfg)
    uniform = rng.uniform(-UNIFORM_EXTENT, UNIFORM_EXTENT, (labels.uniform_queries, 3))
    surface, _ = _sample_surface(mesh_table, labels.surface_queries, rng)
    noise = max(labels.surface_noise * size, labels.min_surface_noise_m)
    surface = surface + rng.normal(0.0, noise, surface.shape)
    near = (surface - box.center) @ box.rotation / (size / 2)  # table -> canonical
    queries = np.vstack([uniform, near])
    scene = raycasting_scene([mesh_table])
    table = queries * (size / 2) @ box.rotation.T + box.center
    inside = scene.compute_occupancy(o3d.core.Tensor(table.astype(np.float32))).numpy()
    return queries.astype(np.float16), inside > 0.5


def _sample_surface(mesh, count: int, rng: np.random.Generator):
    """Area-weighted surface samples (count, 3) with our rng (trimesh's uses global state)."""
    tri = np.asarray(mesh.triangles)  # (F, 3, 3)
    area = np.asarray(mesh.area_faces)
    face = rng.choice(len(area), count, p=area / area.sum())
    r = rng.uniform(size=(count, 2))
    flip = r.sum(1) > 1
    r[flip] = 1 - r[flip]
    t = tri[face]
    return t[:, 0] + r[:, :1] * (t[:, 1] - t[:, 0]) + r[:, 1:] * (t[:, 2] - t[:, 0]), face


def scene_samples(scene, cfg: CompletionConfig, perception: PerceptionConfig,
                  labels: LabelConfig, seed: int) -> dict[str, np.ndarray]:
    """Arrays of ObjectSamples for every view and visible object of one SynthScene."""
    rng = np.random.default_rng([labels.seed, seed])
    rows: list[dict] = []
    meshes = [obj.mesh_world() for obj in scene.objects]
    for view in scene.views:
        frame = RGBDFrame(color=view.color, depth_m=view.depth_m, intrinsics=view.intrinsics)
        found = (segmented_objects(view, frame, perception) if labels.pixels == "segmentation"
                 else true_objects(view, frame, perception, len(scene.objects)))
        for k, table, pts, cols, box, grid in found:
            # the true table frame is the world's: its meshes stay as they are (same bytes)
            mesh_table = meshes[k] if labels.pixels == "truth" else meshes[k].copy(
                ).apply_transform(table.table_from_cam @ np.linalg.inv(view.world_from_cam))
            queries, inside = label_queries(mesh_table, box, cfg, labels, rng)
            pick = rng.choice(len(pts), CACHED_POINTS, replace=len(pts) < CACHED_POINTS)
            rows.append(dict(points=pts[pick].astype(np.float32),
                             colors=cols[pick].astype(np.float32),
                             center=box.center, rotation=box.rotation, extents=box.extents,
                             carved=np.round(carving_in_cube(grid, box, cfg) * 255
                                             ).astype(np.uint8),
                             queries=queries, labels=inside, layout=scene.layout,
                             split=scene.objects[k].split))
    if not rows:
        return {}
    return {key: np.stack([r[key] for r in rows]) for key in rows[0]}


def true_objects(view, frame: RGBDFrame, perception: PerceptionConfig, n_objects: int):
    """(object index, table, points (P, 3) table frame, colours, box, carved grid) of each
    object with MIN_OBJECT_POINTS clean pixels of its ground-truth mask above the
    ground-truth table."""
    table = gt_table(view.world_from_cam)
    points_cam, colors, pixels = backproject_depth(frame)
    label_of_point = view.masks.reshape(-1)[pixels]
    for k in range(n_objects):
        sel = label_of_point == k + 1
        if sel.sum() < MIN_OBJECT_POINTS:
            continue
        pts, cols, _, _ = remove_outliers(points_cam[sel], colors[sel], pixels[sel], perception)
        pts = transform_points(table.table_from_cam, pts)
        keep = pts[:, 2] > perception.above_table_min_m
        if keep.sum() < MIN_OBJECT_POINTS:
            continue
        box, grid = carve_object(pts[keep], table, frame, perception)
        yield k, table, pts[keep], cols[keep], box, grid


def segmented_objects(view, frame: RGBDFrame, perception: PerceptionConfig):
    """The same tuples for the geometric segmentation's objects (as a build perceives them,
    in its fitted table frame) whose pixels match one true object's valid mask at MATCH_IOU
    or more; none when no table is found."""
    try:
        result = perceive_geometric(frame, perception, complete=True)
    except PerceptionError:
        return
    truth = np.where(frame.depth_m.reshape(-1) > 0, view.masks.reshape(-1), 0)
    true_sizes = np.bincount(truth)
    for obj in result.objects:
        ids, counts = np.unique(truth[obj.pixel_indices], return_counts=True)
        best = int(np.argmax(counts))
        if ids[best] == 0 or len(obj.points_table) < MIN_OBJECT_POINTS:
            continue
        union = true_sizes[ids[best]] + len(obj.pixel_indices) - counts[best]
        if counts[best] / union >= MATCH_IOU:
            yield (int(ids[best]) - 1, result.table, obj.points_table, obj.colors, obj.box,
                   obj.grid)


def check_labels(labels: LabelConfig) -> None:
    """Raise ConfigError for an unknown pixel source."""
    if labels.pixels not in PIXEL_SOURCES:
        raise ConfigError(f"labels.pixels = {labels.pixels!r}; valid: {', '.join(PIXEL_SOURCES)}")


def _cache_scene(dataset, index: int, path: Path, cfg: CompletionConfig,
                 perception: PerceptionConfig, labels: LabelConfig) -> None:
    """Write scene `index`'s samples to path (dataset: a loaded data set or its folder)."""
    dataset = load_dataset(dataset) if isinstance(dataset, str) else dataset
    arrays = scene_samples(dataset.load_scene(index), cfg, perception, labels, index)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")  # one writer per name
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)


def build_completion_cache(data_dir: str | Path, cfg: CompletionConfig,
                           perception: PerceptionConfig, labels: LabelConfig,
                           cache_dir: str | Path,
                           progress: Callable[[dict], None] | None = None,
                           workers: int = 1) -> ObjectSamples:
    """Compute (or read) the cached samples of every scene; returns them stacked. workers:
    processes computing the missing scenes (a segmentation cache runs a perception pass per
    view, about 1.5 s each)."""
    check_labels(labels)  # before the cache folder is made
    dataset = load_dataset(data_dir)
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    # a segmentation's samples depend on every perception setting, the truth's on the carving's
    fields = (CACHED_PERCEPTION_FIELDS if labels.pixels == "truth"
              else [f.name for f in dataclasses.fields(perception)])
    label_key = dataclasses.asdict(labels)
    if labels.pixels == "truth":  # the key of the caches made before the choice existed
        del label_key["pixels"]
    key = json.dumps({"version": CACHE_VERSION, "data": str(Path(data_dir).resolve()),
                      "seed": dataset.seed, "carve_res": cfg.carve_res,
                      "box_margin": cfg.box_margin, "min_box_m": cfg.min_box_m,
                      "labels": label_key,
                      "perception": {name: getattr(perception, name) for name in fields}},
                     sort_keys=True)
    key_path = cache_dir / "key.json"
    if key_path.is_file() and key_path.read_text() != key:
        raise DataError(f"{cache_dir}: cache was built from other data or settings; delete "
                        "the folder or use another --out")
    key_path.write_text(key)
    n = len(dataset) if labels.max_scenes <= 0 else min(labels.max_scenes, len(dataset))
    parts = []
    paths = [cache_dir / f"{dataset.scene_ids[i]}.npz" for i in range(n)]
    missing = [i for i in range(n) if not paths[i].is_file()]
    if workers > 1 and len(missing) > 1:  # seeded per scene: the same files as one process
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        spawn = multiprocessing.get_context("spawn")  # no fork of torch's and open3d's threads
        with ProcessPoolExecutor(min(workers, len(missing)), mp_context=spawn) as pool:
            jobs = [pool.submit(_cache_scene, str(data_dir), i, paths[i], cfg, perception,
                                labels) for i in missing]
            for job in jobs:
                job.result()
    for i, path in enumerate(paths):
        if not path.is_file():
            _cache_scene(dataset, i, path, cfg, perception, labels)
        with np.load(path) as data:
            if len(data.files):
                parts.append({k: data[k] for k in data.files}
                             | {"scene": np.full(len(data["center"]), i)})
        if progress is not None:
            progress({"cache_scene": i + 1, "of": n})
    if not parts:
        raise DataError(f"{data_dir}: no object with >= {MIN_OBJECT_POINTS} clean pixels in "
                        "any view; regenerate the data set with visible objects")
    return ObjectSamples(**{f.name: np.concatenate([p[f.name] for p in parts])
                            for f in dataclasses.fields(ObjectSamples)})
