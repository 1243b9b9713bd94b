"""Background parts, all label 0: static boxes (StaticPart: bin walls and floors, and the
edge layout's distractors: a wall or a monitor behind the table, a box on the floor beside
it) and per view a robot-gripper shape entering from the image border (a mesh in the table
frame, rendered for that view only). "Behind" is the table side opposite the first camera."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from real2sim.synth.config import SynthConfig
from real2sim.types import CameraIntrinsics


@dataclass(frozen=True)
class StaticPart:
    """A fixed background box: name, kind ("bin" | "wall" | "monitor" | "floor_box"),
    size_m (3,) full extents, table_from_part (4, 4); collides: part of the drop simulation."""

    name: str
    kind: str
    size_m: tuple[float, float, float]
    table_from_part: np.ndarray
    collides: bool


def _box_pose(center_table) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = center_table
    return pose


def edge_distractors(rng: np.random.Generator, cfg: SynthConfig,
                     camera_azimuth_rad: float) -> tuple[list[StaticPart], np.ndarray]:
    """(static parts, camera target offset (3,) table frame towards the far edge)."""
    sx, sy, _ = cfg.table_size_m
    floor = -cfg.floor_below_m
    back = -np.array([np.cos(camera_azimuth_rad), np.sin(camera_azimuth_rad)])
    axis = int(abs(back[1]) > abs(back[0]))  # 0: the far edge is at x = +-sx/2
    sign = float(np.sign(back[axis]) or 1.0)
    half_table = (sx / 2, sy / 2)
    parts = []
    kinds = ["wall", "monitor", "floor_box"]
    chosen = [k for k in kinds if rng.random() < 0.6] or [kinds[int(rng.integers(3))]]
    if "wall" in chosen:
        gap, top, width = rng.uniform(0.02, 0.3), rng.uniform(0.3, 0.9), rng.uniform(1.5, 3.0)
        size = [0.05, width, top - floor] if axis == 0 else [width, 0.05, top - floor]
        center = np.zeros(3)
        center[axis] = sign * (half_table[axis] + gap + 0.025)
        center[2] = (top + floor) / 2
        parts.append(StaticPart("wall", "wall", tuple(size), _box_pose(center), False))
    if "monitor" in chosen and "wall" not in chosen:
        width, height, bottom = rng.uniform(0.45, 0.7), rng.uniform(0.28, 0.42), \
            rng.uniform(0.05, 0.25)
        offset = rng.uniform(0.05, 0.3)
        center = np.zeros(3)
        center[axis] = sign * (half_table[axis] + offset)
        center[1 - axis] = rng.uniform(-0.2, 0.2)
        panel = [0.03, width, height] if axis == 0 else [width, 0.03, height]
        parts.append(StaticPart("monitor", "monitor", tuple(panel),
                                _box_pose([*center[:2], bottom + height / 2]), False))
        post = np.array([*center[:2], (bottom + floor) / 2])
        parts.append(StaticPart("monitor_stand", "monitor", (0.05, 0.05, bottom - floor),
                                _box_pose(post), False))
    if "floor_box" in chosen:
        side = float(rng.choice([-1.0, 1.0]))
        size = rng.uniform([0.2, 0.2, 0.15], [0.45, 0.45, min(0.5, cfg.floor_below_m - 0.1)])
        center = np.zeros(3)
        center[1 - axis] = side * (half_table[1 - axis] + 0.04 + size[1 - axis] / 2)
        center[axis] = rng.uniform(-0.2, 0.2)
        center[2] = floor + size[2] / 2
        parts.append(StaticPart("floor_box", "floor_box", tuple(float(v) for v in size),
                                _box_pose(center), False))
    target = np.zeros(3)
    target[axis] = sign * rng.uniform(0.05, 0.2)
    return parts, target


def gripper_mesh(rng: np.random.Generator, intrinsics: CameraIntrinsics,
                 table_from_cam: np.ndarray, distance_m: float,
                 min_depth_m: float = 0.0) -> trimesh.Trimesh | None:
    """A parallel-jaw gripper on a wrist tube whose fingertips are inside the image near a
    random border and whose tube leaves the image through that border, fingertips at least
    min_depth_m from the camera (the sensor sees them); table frame. None when it would reach
    below the table top."""
    w, h = intrinsics.width, intrinsics.height
    side = int(rng.integers(4))  # 0 left, 1 right, 2 top, 3 bottom
    inset, along = rng.uniform(0.1, 0.3), rng.uniform(0.25, 0.75)
    u = [inset * w, (1 - inset) * w, along * w, along * w][side]
    v = [along * h, along * h, inset * h, (1 - inset) * h][side]
    depth = max(rng.uniform(0.3, 0.6) * distance_m, min_depth_m)
    tip_cam = np.array([(u - intrinsics.cx) / intrinsics.fx,
                        (v - intrinsics.cy) / intrinsics.fy, 1.0]) * depth
    inward = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]][side], float)
    approach = inward + np.array([0.0, 0.0, rng.uniform(0.1, 0.6)])
    approach /= np.linalg.norm(approach)
    opening = rng.uniform(0.02, 0.07)
    parts = [trimesh.creation.box((0.012, 0.022, 0.05)) for _ in range(2)]
    for sign, finger in zip((-1, 1), parts):
        finger.apply_translation([sign * (opening / 2 + 0.006), 0.0, -0.025])
    palm = trimesh.creation.box((opening + 0.05, 0.05, 0.04))
    palm.apply_translation([0.0, 0.0, -0.07])
    wrist = trimesh.creation.cylinder(rng.uniform(0.025, 0.04), 0.6, sections=16)
    wrist.apply_translation([0.0, 0.0, -0.39])
    local = trimesh.util.concatenate([*parts, palm, wrist])
    x_axis = np.cross([0.0, 0.0, 1.0], approach)
    if np.linalg.norm(x_axis) < 1e-6:
        x_axis = np.array([1.0, 0.0, 0.0])
    x_axis /= np.linalg.norm(x_axis)
    cam_from_local = np.eye(4)
    cam_from_local[:3, :3] = np.stack([x_axis, np.cross(approach, x_axis), approach], axis=1)
    cam_from_local[:3, 3] = tip_cam
    local.apply_transform(table_from_cam @ cam_from_local)
    if local.vertices[:, 2].min() < 0.01:
        return None
    return local
