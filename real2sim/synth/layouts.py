"""Scene layouts: which objects a scene has and where they start before the MuJoCo drop.

- sparse: min_objects-max_objects objects scattered over the spawn area (the version 1 scenes).
- clutter: clutter_objects objects in one or two tight piles, so many pairs touch.
- stack: one or two stacks 2-3 high (a flat-topped base lying on its largest face, objects
  placed on top, settled by the drop), plus 0-2 loose objects.
- bin: a tray or bin (walls bin_wall_height_m, background) holding bin_objects objects.
- edge: sparse objects plus distractors off the support surface (a wall or a monitor behind
  the table, a box on the floor beside it) and, per view, a gripper entering from the image
  border (synth/background.py); all of them are background (label 0).
Every layout draws thin flat objects at cfg.thin_fraction per object. mixed draws one layout
per scene with weights cfg.layout_mix (sparse 0.2, clutter 0.25, stack 0.2, bin 0.15,
edge 0.2); a comma-separated list ("sparse,clutter") cycles through its layouts.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from real2sim.synth.background import StaticPart, edge_distractors
from real2sim.synth.config import LAYOUTS, SynthConfig
from real2sim.synth.library import ObjectLibrary, sample_object
from real2sim.synth.shapes import Shape

SpawnFn = Callable[[np.random.Generator], np.ndarray]  # -> (N, 4, 4) table_from_object


@dataclass
class LayoutPlan:
    """shapes to drop; spawn(rng) their start poses; statics: background boxes; inner_bin:
    (half x, half y, table_from_bin) of the bin's inside or None; target_offset_m: where the
    cameras look (table frame)."""

    layout: str
    shapes: list[Shape]
    spawn: SpawnFn
    statics: list[StaticPart] = field(default_factory=list)
    inner_bin: tuple | None = None
    target_offset_m: np.ndarray = field(default_factory=lambda: np.zeros(3))


def choose_layout(rng: np.random.Generator, cfg: SynthConfig, index: int) -> str:
    """The layout of scene `index`: cfg.layout; a comma-separated list cycles through its
    names (scene i gets name i mod n: equal counts per layout); mixed draws by layout_mix."""
    names = cfg.layout.split(",")
    if len(names) > 1:
        return names[index % len(names)]
    if cfg.layout != "mixed":
        return cfg.layout
    weights = np.asarray(cfg.layout_mix, float)
    return LAYOUTS[int(rng.choice(len(LAYOUTS), p=weights / weights.sum()))]


def plan_layout(layout: str, rng: np.random.Generator, library: ObjectLibrary, split: str,
                cfg: SynthConfig, camera_azimuth_rad: float) -> LayoutPlan:
    """The objects and start poses of one scene of `layout`."""
    draw = lambda max_extent=1.0: sample_object(  # noqa: E731
        rng, library, split, bool(rng.random() < cfg.thin_fraction), cfg, max_extent)
    if layout == "clutter":
        n = int(rng.integers(cfg.clutter_objects[0], cfg.clutter_objects[1] + 1))
        shapes = [draw(0.22) for _ in range(n)]
        return LayoutPlan(layout, shapes, _pile_spawn(shapes, int(rng.integers(1, 3)), cfg))
    if layout == "stack":
        return _plan_stack(rng, library, split, cfg, draw)
    if layout == "bin":
        return _plan_bin(rng, cfg, draw)
    n = int(rng.integers(cfg.min_objects, cfg.max_objects + 1))
    shapes = [draw() for _ in range(n)]
    plan = LayoutPlan(layout, shapes, lambda r: scatter_poses(shapes, r, _uniform_xy(cfg)))
    if layout == "edge":
        plan.statics, plan.target_offset_m = edge_distractors(rng, cfg, camera_azimuth_rad)
    return plan


def _uniform_xy(cfg: SynthConfig, center=(0.0, 0.0), half=None):
    hx, hy = cfg.spawn_half_extent_m if half is None else half
    return lambda r, k: np.asarray(center) + r.uniform([-hx, -hy], [hx, hy])


def _pile_spawn(shapes: list[Shape], n_piles: int, cfg: SynthConfig) -> SpawnFn:
    def spawn(rng):
        hx, hy = cfg.spawn_half_extent_m
        centers = rng.uniform([-hx * .6, -hy * .6], [hx * .6, hy * .6], size=(n_piles, 2))
        pile = rng.integers(n_piles, size=len(shapes))
        spread = rng.uniform(0.03, 0.05)
        return scatter_poses(shapes, rng, lambda r, k: centers[pile[k]] + r.normal(0, spread, 2),
                             gap_m=0.004)
    return spawn


def _plan_stack(rng, library, split, cfg, draw) -> LayoutPlan:
    shapes, levels = [], []  # levels[k] = (stack index, height in the stack)
    for s in range(int(rng.integers(1, 3))):
        height = int(rng.integers(2, 4))
        for level in range(height):
            flat_top = level < height - 1
            thin = bool(rng.random() < (0.35 if flat_top else cfg.thin_fraction))
            shapes.append(sample_object(rng, library, split, thin, cfg, 0.25 if level == 0
                                        else 0.18, flat_top=flat_top))
            levels.append((s, level))
    for _ in range(int(rng.integers(0, 3))):
        shapes.append(draw())
        levels.append((-1, 0))

    top_level = {s: max(lv for st, lv in levels if st == s) for s, _ in levels if s >= 0}

    def spawn(r):
        hx, hy = cfg.spawn_half_extent_m
        centers = [np.array([-hx * .5, 0.0]), np.array([hx * .5, 0.0])]
        rotations, xy = [], []
        for k, (s, level) in enumerate(levels):
            if s < 0:
                rotations.append(flat_rotation(shapes[k], r) if shapes[k].thin
                                 else random_rotation(r))
                xy.append(r.uniform([-hx, hy * .5], [hx, hy]))
                continue
            flat = level < top_level[s] or shapes[k].thin or _is_boxy(shapes[k])
            rotations.append(flat_rotation(shapes[k], r) if flat else upright_rotation(r))
            xy.append(centers[s] + r.normal(0, 0.01, 2))
        return scatter_poses(shapes, r, lambda _, k: xy[k], rotations, gap_m=0.002)
    return LayoutPlan("stack", shapes, spawn)


def _plan_bin(rng, cfg, draw) -> LayoutPlan:
    inner = rng.uniform([0.26, 0.20], [0.42, 0.32])
    wall_h = rng.uniform(*cfg.bin_wall_height_m)
    wall_t, floor_t = rng.uniform(0.006, 0.012), rng.uniform(0.005, 0.010)
    table_from_bin = np.eye(4)
    table_from_bin[:3, :3] = Rotation.from_euler("z", rng.uniform(-0.4, 0.4)).as_matrix()
    table_from_bin[:2, 3] = rng.uniform(-0.05, 0.05, 2)
    parts = [("bin_floor", (inner[0] + 2 * wall_t, inner[1] + 2 * wall_t, floor_t),
              (0.0, 0.0, floor_t / 2))]
    for sign in (-1, 1):
        parts.append((f"bin_wall_x{'-+'[sign > 0]}", (wall_t, inner[1] + 2 * wall_t, wall_h),
                      (sign * (inner[0] + wall_t) / 2, 0.0, wall_h / 2)))
        parts.append((f"bin_wall_y{'-+'[sign > 0]}", (inner[0], wall_t, wall_h),
                      (0.0, sign * (inner[1] + wall_t) / 2, wall_h / 2)))
    statics = []
    for name, size, center in parts:
        pose = table_from_bin.copy()
        pose[:3, 3] = table_from_bin[:3, :3] @ np.asarray(center) + table_from_bin[:3, 3]
        statics.append(StaticPart(name, "bin", tuple(float(v) for v in size), pose, True))
    n = int(rng.integers(cfg.bin_objects[0], cfg.bin_objects[1] + 1))
    shapes = [draw(0.6 * float(inner.min())) for _ in range(n)]
    half = inner / 2 - 0.03

    def spawn(r):
        def xy(_, k):
            local = r.uniform(-half, half)
            return table_from_bin[:2, :2] @ local + table_from_bin[:2, 3]
        return scatter_poses(shapes, r, xy, floor_z=floor_t, gap_m=0.004)
    return LayoutPlan("bin", shapes, spawn, statics, (float(inner[0] / 2), float(inner[1] / 2),
                                                      table_from_bin))


def _is_boxy(shape: Shape) -> bool:
    return shape.kind in ("box", "book", "phone") or shape.family in ("box", "toy_block") \
        or "box" in shape.kind


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    quat = rng.normal(size=4)
    return Rotation.from_quat(quat / np.linalg.norm(quat)).as_matrix()


def upright_rotation(rng: np.random.Generator) -> np.ndarray:
    return Rotation.from_euler("z", rng.uniform(0, 2 * np.pi)).as_matrix()


def flat_rotation(shape: Shape, rng: np.random.Generator) -> np.ndarray:
    """Thinnest axis of the object's bounds vertical (lying on its largest face), random yaw."""
    axis = int(np.argmin(shape.mesh.extents))
    to_z = {0: Rotation.from_euler("y", 90, degrees=True),
            1: Rotation.from_euler("x", 90, degrees=True), 2: Rotation.identity()}[axis]
    return (Rotation.from_euler("z", rng.uniform(0, 2 * np.pi)) * to_z).as_matrix()


def scatter_poses(shapes: list[Shape], rng: np.random.Generator,
                  xy_sampler: Callable[[np.random.Generator, int], np.ndarray],
                  rotations: list[np.ndarray] | None = None, floor_z: float = 0.0,
                  gap_m: float = 0.01) -> np.ndarray:
    """(N, 4, 4) start poses: xy from xy_sampler(rng, k), orientation rotations[k] (thin
    objects flat, others random when None), z so each object clears the floor and every
    earlier object whose footprint overlaps (gap_m between them)."""
    poses = np.tile(np.eye(4), (len(shapes), 1, 1))
    tops: list[tuple[np.ndarray, float, float]] = []  # (xy, footprint radius, top z)
    for k, shape in enumerate(shapes):
        if rotations is not None:
            rot = rotations[k]
        else:
            rot = flat_rotation(shape, rng) if shape.thin else random_rotation(rng)
        verts = shape.mesh.vertices @ rot.T  # (V, 3) rotated, object origin at 0
        radius = float(np.linalg.norm(verts[:, :2], axis=1).max())
        xy = np.asarray(xy_sampler(rng, k), float)
        base = floor_z
        for other_xy, other_r, other_top in tops:
            if np.linalg.norm(xy - other_xy) < radius + other_r:
                base = max(base, other_top)
        z = base + gap_m - float(verts[:, 2].min())
        poses[k, :3, :3] = rot
        poses[k, :3, 3] = [xy[0], xy[1], z]
        tops.append((xy, radius, z + float(verts[:, 2].max())))
    return poses
