"""Ray-cast RGB-D views of a synthetic scene with open3d (CPU, no OpenGL).

One RaycastingScene per scene is reused for every view. Geometry ids: 0 the table box,
1 the floor, 2 + k object k, so the instance label (0 table/background, k + 1 object k) is
geometry_id - 1 for objects. Colour is Lambertian under one directional light with cast
shadows plus ambient; the table gets a procedural wood grain.
"""
from __future__ import annotations

from dataclasses import dataclass

import open3d as o3d
import numpy as np
import trimesh

from real2sim.synth.config import SynthConfig
from real2sim.types import CameraIntrinsics

_LIGHT_DIR_WORLD = (np.array([0.35, -0.45, 1.0]) / np.linalg.norm([0.35, -0.45, 1.0])).astype(np.float32)
_AMBIENT = 0.35
_SHADOW_FACTOR = 0.35  # diffuse light left in shadow (indirect light)
_FLOOR_RGB = np.array([0.33, 0.33, 0.36], np.float32)
_WOOD_TEXEL_M = 0.0015  # table texture resolution (~1 px at 0.9 m)
_TABLE_ID, _FLOOR_ID, _FIRST_OBJECT_ID = 0, 1, 2
# YCB-like base colours (8-bit RGB): red, yellow, blue, green, white, brown, orange, ...
PALETTE = np.array([[200, 40, 35], [235, 200, 40], [40, 80, 180], [50, 150, 70],
                    [225, 225, 215], [130, 85, 50], [235, 120, 30], [120, 50, 140],
                    [40, 40, 45], [90, 170, 200], [210, 110, 150], [160, 160, 160]])


@dataclass
class RenderedView:
    """color: (H, W, 3) uint8; depth_m: (H, W) float32 metres, 0 = no hit;
    masks: (H, W) uint8, 0 table/background, k + 1 object k."""

    color: np.ndarray
    depth_m: np.ndarray
    masks: np.ndarray


def make_intrinsics(cfg: SynthConfig) -> CameraIntrinsics:
    """D435-like pinhole at cfg.width x cfg.height; fx, fy given at 640x480 and scaled."""
    scale = cfg.width / 640.0
    return CameraIntrinsics(cfg.fx * scale, cfg.fy * cfg.height / 480.0,
                            (cfg.width - 1) / 2.0, (cfg.height - 1) / 2.0, cfg.width, cfg.height)


def sample_object_colors(rng: np.random.Generator, n_objects: int) -> np.ndarray:
    """(N, 3) uint8 colours: distinct palette entries with a small seeded jitter."""
    order = rng.permutation(len(PALETTE))
    picks = PALETTE[order[np.arange(n_objects) % len(PALETTE)]]
    jitter = rng.integers(-15, 16, size=picks.shape)
    return np.clip(picks + jitter, 0, 255).astype(np.uint8)


def sample_cameras(rng: np.random.Generator, n_views: int, cfg: SynthConfig) -> np.ndarray:
    """(V, 4, 4) world_from_cam: views spread evenly around the table (azimuth), at random
    distance and elevation in the configured ranges, looking at the table centre."""
    offset = rng.uniform(0.0, 2 * np.pi)
    poses = np.empty((n_views, 4, 4))
    for v in range(n_views):
        azimuth = offset + 2 * np.pi * v / n_views + np.deg2rad(
            rng.uniform(-cfg.azimuth_jitter_deg, cfg.azimuth_jitter_deg))
        elevation = np.deg2rad(rng.uniform(*cfg.elevation_range_deg))
        distance = rng.uniform(*cfg.distance_range_m)
        target = np.array([*rng.uniform(-cfg.target_jitter_m, cfg.target_jitter_m, 2), 0.0])
        eye = target + distance * np.array([np.cos(elevation) * np.cos(azimuth),
                                            np.cos(elevation) * np.sin(azimuth),
                                            np.sin(elevation)])
        poses[v] = look_at(eye, target)
    return poses


def look_at(eye_world: np.ndarray, target_world: np.ndarray) -> np.ndarray:
    """(4, 4) world_from_cam of an OpenCV camera (x right, y down, z forward) at eye_world
    looking at target_world, image rows aligned with the world horizon."""
    forward = target_world - eye_world
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right = right / np.linalg.norm(right)
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, down, forward, eye_world
    return pose


class SceneRaycaster:
    """Holds one open3d RaycastingScene for a scene and renders views of it.

    meshes_world: object meshes in world coordinates; colors: (N, 3) uint8 per object;
    wood_seed: picks the table's grain phase and tint.
    """

    def __init__(self, meshes_world: list[trimesh.Trimesh], colors: np.ndarray,
                 cfg: SynthConfig, wood_seed: int):
        self.cfg = cfg
        self.scene = o3d.t.geometry.RaycastingScene(nthreads=1)  # one per worker process
        sx, sy, thickness = cfg.table_size_m
        table = trimesh.creation.box((sx, sy, thickness))
        table.apply_translation([0.0, 0.0, -thickness / 2])
        half = 6.0
        floor = trimesh.Trimesh([[-half, -half, 0], [half, -half, 0], [half, half, 0],
                                 [-half, half, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
        floor.apply_translation([0.0, 0.0, -cfg.floor_below_m])
        for mesh in [table, floor, *meshes_world]:
            self.scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                                     o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
        self.albedo_objects = np.asarray(colors, np.float32).reshape(-1, 3) / np.float32(255.0)
        self._wood_texture = self._make_wood_texture(np.random.default_rng(wood_seed))
        self._dirs_key: CameraIntrinsics | None = None
        self._dirs = np.empty((0, 3), np.float32)

    def render(self, world_from_cam: np.ndarray, intrinsics: CameraIntrinsics,
               rng: np.random.Generator) -> RenderedView:
        """Noise-free depth and masks, colour with seeded sensor noise (cfg.color_noise_std)."""
        h, w = intrinsics.height, intrinsics.width
        rot = world_from_cam[:3, :3].astype(np.float32)
        dirs_world = self._pixel_dirs_cam(intrinsics) @ rot.T  # (H*W, 3), camera z = 1
        rays = np.empty((h * w, 6), np.float32)
        rays[:, :3] = world_from_cam[:3, 3]
        rays[:, 3:] = dirs_world
        hits = self.scene.cast_rays(o3d.core.Tensor(rays), nthreads=1)
        t_hit = hits["t_hit"].numpy().reshape(-1)
        valid = np.isfinite(t_hit)
        idx = np.flatnonzero(valid)
        gid = hits["geometry_ids"].numpy().reshape(-1)[idx].astype(np.int64)
        # camera-frame z of every ray direction is 1, so t_hit is the depth itself
        depth = np.zeros(h * w, np.float32)
        depth[idx] = t_hit[idx]
        masks = np.zeros(h * w, np.uint8)
        masks[idx] = np.where(gid >= _FIRST_OBJECT_ID, gid - (_FIRST_OBJECT_ID - 1), 0)
        normals = hits["primitive_normals"].numpy().reshape(-1, 3)[idx]
        shade = self._shade(rays[idx], t_hit[idx], gid, normals)  # (n_valid, 3) in [0, 1]
        color = np.zeros((h * w, 3), np.float32)
        color[idx] = shade * 255.0
        if self.cfg.color_noise_std > 0:
            color += rng.standard_normal(color.shape, dtype=np.float32) * np.float32(
                self.cfg.color_noise_std)
        return RenderedView(
            color=np.clip(np.rint(color), 0, 255).astype(np.uint8).reshape(h, w, 3),
            depth_m=depth.reshape(h, w), masks=masks.reshape(h, w))

    def _pixel_dirs_cam(self, intrinsics: CameraIntrinsics) -> np.ndarray:
        """(H*W, 3) float32 camera-frame ray directions through pixel centres, z = 1."""
        if self._dirs_key != intrinsics:
            cols, rows = np.meshgrid(np.arange(intrinsics.width, dtype=np.float32),
                                     np.arange(intrinsics.height, dtype=np.float32))
            dirs = np.stack([(cols - intrinsics.cx) / intrinsics.fx,
                             (rows - intrinsics.cy) / intrinsics.fy,
                             np.ones_like(cols)], axis=-1)
            self._dirs, self._dirs_key = dirs.reshape(-1, 3).astype(np.float32), intrinsics
        return self._dirs

    def _shade(self, rays: np.ndarray, t_hit: np.ndarray, gid: np.ndarray,
               normals: np.ndarray) -> np.ndarray:
        """Colour of hit pixels: albedo x (ambient + diffuse x shadow). All inputs are for the
        n hit pixels: rays (n, 6) world, t_hit (n,), gid (n,), normals (n, 3) world."""
        dirs = rays[:, 3:]
        facing = np.einsum("ij,ij->i", normals, dirs) > 0
        normals = np.where(facing[:, None], -normals, normals)  # light the side the camera sees
        points = rays[:, :3] + t_hit[:, None] * dirs  # (n, 3) world
        albedo = np.empty((len(gid), 3), np.float32)
        albedo[:] = _FLOOR_RGB
        on_table = gid == _TABLE_ID
        albedo[on_table] = self._wood_albedo(points[on_table])
        on_object = gid >= _FIRST_OBJECT_ID
        albedo[on_object] = self.albedo_objects[gid[on_object] - _FIRST_OBJECT_ID]
        diffuse = np.clip(normals @ _LIGHT_DIR_WORLD.astype(np.float32), 0.0, None)
        lit = np.flatnonzero(diffuse > 0)
        if len(lit):
            shadow_rays = np.empty((len(lit), 6), np.float32)
            shadow_rays[:, :3] = points[lit] + 1e-4 * normals[lit]
            shadow_rays[:, 3:] = _LIGHT_DIR_WORLD
            blocked = np.isfinite(self.scene.cast_rays(
                o3d.core.Tensor(shadow_rays), nthreads=1)["t_hit"].numpy())
            diffuse[lit[blocked]] *= _SHADOW_FACTOR
        intensity = _AMBIENT + (1.0 - _AMBIENT) * diffuse
        return albedo * intensity[:, None]

    def _wood_albedo(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) wood colour looked up in the grain texture (nearest texel)."""
        tex = self._wood_texture
        sx, sy, _ = self.cfg.table_size_m
        col = ((points_world[:, 0] + sx / 2) / _WOOD_TEXEL_M).astype(np.int64)
        row = ((points_world[:, 1] + sy / 2) / _WOOD_TEXEL_M).astype(np.int64)
        return tex[np.clip(row, 0, tex.shape[0] - 1), np.clip(col, 0, tex.shape[1] - 1)]

    def _make_wood_texture(self, rng: np.random.Generator) -> np.ndarray:
        """(Ty, Tx, 3) float32 table albedo: grain stripes along x that wobble, plus a fine
        streak and per-plank tint, at _WOOD_TEXEL_M per texel."""
        sx, sy, _ = self.cfg.table_size_m
        x = np.arange(int(np.ceil(sx / _WOOD_TEXEL_M)), dtype=np.float32) * _WOOD_TEXEL_M
        y = np.arange(int(np.ceil(sy / _WOOD_TEXEL_M)), dtype=np.float32) * _WOOD_TEXEL_M
        xx, yy = np.meshgrid(x, y)
        p = rng.uniform(0, 2 * np.pi, size=3).astype(np.float32)
        wobble = 0.015 * np.sin(7.0 * xx + p[0]) + 0.004 * np.sin(23.0 * xx + p[1])
        grain = np.sin(2 * np.pi * (yy + wobble) / 0.028 + p[2]) ** 3  # ~3 cm soft stripes
        streak = np.sin(2 * np.pi * (yy + 0.3 * wobble) / 0.0071)
        plank = rng.uniform(0.92, 1.05, size=int(sy / 0.12) + 1)[(yy / 0.12).astype(int)]
        tone = (0.9 + 0.07 * grain + 0.015 * streak) * plank
        rgb = np.array([0.62, 0.44, 0.27]) * rng.uniform(0.85, 1.1)
        return (rgb[None, None, :] * tone[..., None]).astype(np.float32)
