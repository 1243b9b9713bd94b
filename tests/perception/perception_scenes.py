"""Test scenes for perception: synthetic tabletop frames rendered by analytic ray casting,
and the real captures.

A scene is a table (z = 0, a finite rectangle) seen by an oblique pinhole camera, with yawed
boxes and upright cylinders on it. Rendering is exact (no noise unless asked), so tests can
compare against the true geometry.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from real2sim.config import InputConfig
from real2sim.types import CameraIntrinsics, RGBDFrame
from real2sim.synth.render import look_at  # the library's camera convention

SHARED_REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
TABLE_RGB = (0.55, 0.45, 0.35)


@dataclass
class Box:
    center_xy: tuple[float, float]
    extents: tuple[float, float, float]
    yaw_deg: float
    rgb: tuple[float, float, float]
    base_z: float = 0.0  # height of its bottom face (> 0: on another box, or floating)


@dataclass
class Cylinder:
    center_xy: tuple[float, float]
    radius: float
    height: float
    rgb: tuple[float, float, float]


@dataclass
class Cup:
    """An upright open cup: a tube of wall thickness `wall` on a floor `base` thick."""

    center_xy: tuple[float, float]
    radius: float
    height: float
    wall: float
    base: float
    rgb: tuple[float, float, float]


@dataclass
class Scene:
    shapes: list = field(default_factory=list)
    table_half: tuple[float, float] = (0.4, 0.4)
    wall_y: float | None = None  # a vertical wall facing the camera at this table y
    eye: tuple[float, float, float] = (0.0, -0.45, 0.42)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    size: tuple[int, int] = (200, 150)  # W, H
    focal_px: float = 180.0
    roll_deg: float = 0.0  # image rotation about the optical axis (180: upside down)


def strip_grid(widths):
    """A 20-row grid cut into vertical strips of the given widths (columns): (labels (N,),
    grid edges (E, 2), (E,) whether an edge crosses a strip boundary)."""
    labels_row = np.repeat(np.arange(len(widths)), widths)
    rows, cols = np.mgrid[0:20, 0:len(labels_row)]
    labels = labels_row[cols].reshape(-1)
    index = rows * cols.shape[1] + cols
    edges = np.concatenate([np.stack([index[:, :-1].ravel(), index[:, 1:].ravel()], 1),
                            np.stack([index[:-1].ravel(), index[1:].ravel()], 1)])
    return labels, edges, labels[edges[:, 0]] != labels[edges[:, 1]]


def side_by_side_view(rgb_a, rgb_b):
    """A PartView of two 5 cm blocks side by side (300 points each, parts 0 and 1) of these
    colours, for the judges' guards."""
    from real2sim.perception.part_pairs import PartView
    rng = np.random.default_rng(1)
    points = np.concatenate([rng.uniform([x, -0.025, 0.0], [x + 0.05, 0.025, 0.05], (300, 3))
                             for x in (-0.05, 0.0)])
    return PartView(np.repeat([0, 1], 300), points, np.repeat([rgb_a, rgb_b], 300, axis=0),
                    np.tile([0.0, 0.0, 1.0], (600, 1)), np.zeros((0, 2), np.int64),
                    np.arange(600))


class AlwaysOneJudge:
    """A CreaseJudge stand-in that finds every pair one object (to test the guards that
    overrule the judge)."""
    threshold = 0.5

    def probabilities(self, features):
        return np.ones(len(features))


def hit_box(o: np.ndarray, d: np.ndarray, box: Box) -> np.ndarray:
    """(P,) ray parameter of the first hit of rays o + t d with a yawed box on z = 0 (inf)."""
    a = np.deg2rad(box.yaw_deg)
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    centre = np.array([*box.center_xy, box.base_z + box.extents[2] / 2])
    ol, dl = (o - centre) @ rot, d @ rot
    half = np.array(box.extents) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-half - ol) / dl, (half - ol) / dl
    t_near = np.nanmax(np.minimum(t1, t2), axis=1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((t_near <= t_far) & (t_near > 0), t_near, np.inf)


def hit_cylinder(o: np.ndarray, d: np.ndarray, cyl: Cylinder) -> np.ndarray:
    """(P,) first hit with an upright closed cylinder standing on z = 0 (inf when missed)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        t_side, _ = _cylinder_roots(o, d, cyl.center_xy, cyl.radius)
        z_side = o[:, 2] + t_side * d[:, 2]
        t_side = np.where((t_side > 0) & (z_side >= 0) & (z_side <= cyl.height), t_side, np.inf)
        t_cap = (cyl.height - o[:, 2]) / d[:, 2]
    cap = o + t_cap[:, None] * d
    inside = (cap[:, 0] - cyl.center_xy[0]) ** 2 + (cap[:, 1] - cyl.center_xy[1]) ** 2
    t_cap = np.where((t_cap > 0) & (inside <= cyl.radius ** 2), t_cap, np.inf)
    return np.minimum(t_side, t_cap)


def _cylinder_roots(o: np.ndarray, d: np.ndarray, center_xy, radius: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(P,) entry and exit ray parameters of the infinite vertical cylinder (nan if missed)."""
    ox, oy = o[:, 0] - center_xy[0], o[:, 1] - center_xy[1]
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (ox * d[:, 0] + oy * d[:, 1])
    c = ox ** 2 + oy ** 2 - radius ** 2
    root = np.sqrt(b * b - 4 * a * c)
    return (-b - root) / (2 * a), (-b + root) / (2 * a)


def hit_cup(o: np.ndarray, d: np.ndarray, cup: Cup) -> np.ndarray:
    """(P,) first hit with an open cup: its outer side, the rim's ring, and (for rays that
    come in through the opening) the inner wall and the floor."""
    inner = cup.radius - cup.wall
    with np.errstate(invalid="ignore", divide="ignore"):
        outer_in, _ = _cylinder_roots(o, d, cup.center_xy, cup.radius)
        z = o[:, 2] + outer_in * d[:, 2]
        hits = [np.where((outer_in > 0) & (z >= 0) & (z <= cup.height), outer_in, np.inf)]
        t_top = (cup.height - o[:, 2]) / d[:, 2]
        top = o + t_top[:, None] * d
        rho = np.hypot(top[:, 0] - cup.center_xy[0], top[:, 1] - cup.center_xy[1])
        hits.append(np.where((t_top > 0) & (rho >= inner) & (rho <= cup.radius), t_top, np.inf))
        through = (t_top > 0) & (rho < inner)  # the ray enters the opening
        _, inner_out = _cylinder_roots(o, d, cup.center_xy, inner)
        z = o[:, 2] + inner_out * d[:, 2]
        hits.append(np.where(through & (z >= cup.base) & (z <= cup.height), inner_out, np.inf))
        t_floor = (cup.base - o[:, 2]) / d[:, 2]
        floor = o + t_floor[:, None] * d
        rho = np.hypot(floor[:, 0] - cup.center_xy[0], floor[:, 1] - cup.center_xy[1])
        hits.append(np.where(through & (rho < inner), t_floor, np.inf))
    return np.nan_to_num(np.min(np.stack(hits, axis=1), axis=1), nan=np.inf, posinf=np.inf)


def hit_shape(o: np.ndarray, d: np.ndarray, shape) -> np.ndarray:
    if isinstance(shape, Box):
        return hit_box(o, d, shape)
    return hit_cup(o, d, shape) if isinstance(shape, Cup) else hit_cylinder(o, d, shape)


def render_scene(scene: Scene, noise_m: float = 0.0, seed: int = 0
                 ) -> tuple[RGBDFrame, np.ndarray, np.ndarray]:
    """Returns (frame without extrinsics, gt labels (H, W) int: 0 table/none, k+1 shape k,
    table_from_cam (4, 4))."""
    w, h = scene.size
    intr = CameraIntrinsics(scene.focal_px, scene.focal_px, (w - 1) / 2, (h - 1) / 2, w, h)
    table_from_cam = look_at(np.array(scene.eye, float), np.array(scene.target, float))
    a = np.deg2rad(scene.roll_deg)
    roll = np.eye(4)
    roll[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    table_from_cam = table_from_cam @ roll
    v, u = np.mgrid[0:h, 0:w]
    rays_cam = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, float)],
                        axis=-1).reshape(-1, 3)
    d = rays_cam @ table_from_cam[:3, :3].T  # z_cam of o + t d is t
    o = np.broadcast_to(table_from_cam[:3, 3], d.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_table = -o[:, 2] / d[:, 2]
    p = o + t_table[:, None] * d
    on_table = (t_table > 0) & (np.abs(p[:, 0]) <= scene.table_half[0]) & (
        np.abs(p[:, 1]) <= scene.table_half[1])
    hits = [np.where(on_table, t_table, np.inf)]
    rgbs = [TABLE_RGB]
    if scene.wall_y is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            t_wall = (scene.wall_y - o[:, 1]) / d[:, 1]
        hits.append(np.where(t_wall > 0, t_wall, np.inf))
        rgbs.append((0.8, 0.8, 0.75))
    for shape in scene.shapes:
        hits.append(hit_shape(o, d, shape))
        rgbs.append(shape.rgb)
    hits = np.stack(hits, axis=1)
    first = np.argmin(hits, axis=1)
    t = hits[np.arange(len(first)), first]
    valid = np.isfinite(t)
    depth = np.where(valid, t, 0.0)
    if noise_m:
        depth = np.where(valid, depth + np.random.default_rng(seed).normal(0, noise_m, len(t)), 0)
    color = (np.array(rgbs)[first] * 255).round().astype(np.uint8)
    color[~valid] = 0
    offset = 2 if scene.wall_y is not None else 1
    labels = np.where(valid & (first >= offset), first - offset + 1, 0)
    frame = RGBDFrame(color=color.reshape(h, w, 3), depth_m=depth.reshape(h, w).astype(np.float32),
                      intrinsics=intr)
    return frame, labels.reshape(h, w), table_from_cam


def load_real(name: str) -> RGBDFrame:
    """A real capture from ../shared/data/real through the project loader; skips when absent."""
    folder = SHARED_REAL / name
    if not (folder / "depth.png").is_file():
        pytest.skip(f"real capture {folder} not found")
    from real2sim.io.frame import load_frame
    return load_frame(folder / "color.png", folder / "depth.png", str(folder / "intrinsics.json"),
                      None, InputConfig())
