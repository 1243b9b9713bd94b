"""Ray-cast RGB-D views of a synthetic scene with open3d (CPU, no OpenGL).

One RaycastingScene per scene is reused for every view. Geometry ids: 0 the table box,
1 the floor, then the static background boxes (bins, distractors), then the objects, so the
instance label is 0 for everything but objects (k + 1 for object k). Colour: albedo from
synth.appearance (table texture, object materials) x (ambient + key light x cast shadow),
a Blinn-Phong highlight on shiny materials, the light's tint and a per-view exposure. A mesh
given for one view only (the edge layout's gripper) is ray-cast in its own small scene and
composited by depth; it casts no shadow.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from real2sim.native import load_open3d
from real2sim.synth.appearance import Lighting, Material, lookup_texture, pattern_albedo
from real2sim.synth.config import SynthConfig
from real2sim.types import CameraIntrinsics

o3d = load_open3d()  # open3d without its visualisation stack (real2sim/native.py)

_SHADOW_FACTOR = 0.35  # diffuse light left in shadow (indirect light)
_TABLE_ID, _FLOOR_ID = 0, 1
# surface codes of RenderedView.surface
SURFACE_NONE, SURFACE_TABLE, SURFACE_FLOOR, SURFACE_STATIC, SURFACE_VIEW_EXTRA, \
    SURFACE_OBJECT = range(6)


@dataclass
class RenderedView:
    """color: (H, W, 3) uint8; depth_m: (H, W) float32 metres, 0 = no hit;
    masks: (H, W) uint8, 0 table/background, k + 1 object k; surface: (H, W) uint8 SURFACE_*
    code of what each pixel sees; dropout: (H, W) float32 chance the sensor loses the pixel
    (dark and shiny materials)."""

    color: np.ndarray
    depth_m: np.ndarray
    masks: np.ndarray
    surface: np.ndarray
    dropout: np.ndarray


@dataclass
class SceneLook:
    """Everything about colour: per object material and object_from_table (4, 4) (pattern
    lookups) and face_rgb ((F, 3) uint8 or None); statics_rgb (S, 3) float32; table texture
    (Ty, Tx, 3) float32; floor_rgb (3,); lighting."""

    materials: list[Material]
    object_from_table: list[np.ndarray]
    face_rgb: list[np.ndarray | None]
    statics_rgb: np.ndarray
    table_texture: np.ndarray
    floor_rgb: np.ndarray
    lighting: Lighting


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


def camera_rays(table_from_cam: np.ndarray, intrinsics: CameraIntrinsics, stride: int = 1,
                margin: int = 0) -> o3d.core.Tensor:
    """(H', W', 6) float32 rays (origin, direction; table frame) through pixels u = -margin,
    -margin + stride, ... < width + margin (rows likewise); direction has camera z = 1 so the
    hit distance is the depth. Pixel centres at integer coordinates (cx = (W - 1) / 2)."""
    cols = len(range(-margin, intrinsics.width + margin, stride))
    rows = len(range(-margin, intrinsics.height + margin, stride))
    # open3d puts pixel centres at i + 0.5: shift the principal point to match ours
    k = np.array([[intrinsics.fx / stride, 0.0, (intrinsics.cx + margin) / stride + 0.5],
                  [0.0, intrinsics.fy / stride, (intrinsics.cy + margin) / stride + 0.5],
                  [0.0, 0.0, 1.0]])
    return o3d.t.geometry.RaycastingScene.create_rays_pinhole(
        o3d.core.Tensor(k), o3d.core.Tensor(np.linalg.inv(table_from_cam)), cols, rows)


def _add(scene, mesh: trimesh.Trimesh) -> None:
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))


class SceneRaycaster:
    """One open3d RaycastingScene of a scene; renders its views.

    meshes_table: object meshes in the table frame; statics_table: background meshes (bin
    parts, distractors) in the table frame; look: their colours and the lighting.
    """

    def __init__(self, meshes_table: list[trimesh.Trimesh],
                 statics_table: list[trimesh.Trimesh], look: SceneLook, cfg: SynthConfig):
        self.cfg, self.look = cfg, look
        self.scene = o3d.t.geometry.RaycastingScene(nthreads=1)  # one per worker process
        sx, sy, thickness = cfg.table_size_m
        table = trimesh.creation.box((sx, sy, thickness))
        table.apply_translation([0.0, 0.0, -thickness / 2])
        half = 6.0
        floor = trimesh.Trimesh([[-half, -half, 0], [half, -half, 0], [half, half, 0],
                                 [-half, half, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
        floor.apply_translation([0.0, 0.0, -cfg.floor_below_m])
        for mesh in [table, floor, *statics_table, *meshes_table]:
            _add(self.scene, mesh)
        self.first_object_id = 2 + len(statics_table)
        self.n_objects = len(meshes_table)

    def render(self, table_from_cam: np.ndarray, intrinsics: CameraIntrinsics,
               rng: np.random.Generator, extra: trimesh.Trimesh | None = None,
               extra_rgb: np.ndarray | None = None) -> RenderedView:
        """Noise-free depth, masks and surface codes; colour with seeded sensor noise.
        extra: a mesh (table frame) seen in this view only, albedo extra_rgb (3,)."""
        h, w = intrinsics.height, intrinsics.width
        rays_o3d = camera_rays(table_from_cam, intrinsics)
        rays = rays_o3d.numpy().reshape(-1, 6)  # (H*W, 6) origin, direction with camera z = 1
        hits = self.scene.cast_rays(rays_o3d, nthreads=1)
        t_hit = hits["t_hit"].numpy().reshape(-1)
        gid = hits["geometry_ids"].numpy().reshape(-1).astype(np.int64)
        prim = hits["primitive_ids"].numpy().reshape(-1).astype(np.int64)
        normals = hits["primitive_normals"].numpy().reshape(-1, 3)
        if extra is not None:
            side = o3d.t.geometry.RaycastingScene(nthreads=1)
            _add(side, extra)
            near = side.cast_rays(rays_o3d, nthreads=1)
            t_near = near["t_hit"].numpy().reshape(-1)
            closer = np.isfinite(t_near) & ~(t_near >= t_hit)
            t_hit = np.where(closer, t_near, t_hit)
            gid[closer] = -1  # -1: the view's extra mesh
            normals[closer] = near["primitive_normals"].numpy().reshape(-1, 3)[closer]
        idx = np.flatnonzero(np.isfinite(t_hit))
        # camera-frame z of every ray direction is 1, so t_hit is the depth itself
        depth = np.zeros(h * w, np.float32)
        depth[idx] = t_hit[idx]
        g = gid[idx]
        masks = np.zeros(h * w, np.uint8)
        masks[idx] = np.where(g >= self.first_object_id, g - (self.first_object_id - 1), 0)
        surface = np.zeros(h * w, np.uint8)
        surface[idx] = self._surface_codes(g)
        color = np.zeros((h * w, 3), np.float32)
        dropout = np.zeros(h * w, np.float32)
        color[idx], dropout[idx] = self._shade(rays[idx], t_hit[idx], g, prim[idx],
                                               normals[idx], extra_rgb)
        color *= np.float32(rng.uniform(0.85, 1.15) * 255.0)  # exposure
        if self.cfg.color_noise_std > 0:
            color += rng.standard_normal(color.shape, dtype=np.float32) * np.float32(
                self.cfg.color_noise_std)
        return RenderedView(
            color=np.clip(np.rint(color), 0, 255).astype(np.uint8).reshape(h, w, 3),
            depth_m=depth.reshape(h, w), masks=masks.reshape(h, w),
            surface=surface.reshape(h, w), dropout=dropout.reshape(h, w))

    def amodal_counts(self, table_from_cam: np.ndarray, intrinsics: CameraIntrinsics,
                      stride: int, margin: int) -> np.ndarray:
        """(N,) lattice rays (every `stride` pixels, image grown by `margin` pixels on each
        side) that pass through each object, occluded or not."""
        rays = camera_rays(table_from_cam, intrinsics, stride, margin)
        found = self.scene.list_intersections(rays.reshape((-1, 6)), nthreads=1)
        splits = found["ray_splits"].numpy().astype(np.int64)
        ray_of = np.repeat(np.arange(len(splits) - 1), np.diff(splits))
        gids = found["geometry_ids"].numpy().astype(np.int64)
        on_object = gids >= self.first_object_id
        pairs = np.unique(np.stack([ray_of[on_object], gids[on_object]], 1), axis=0)
        return np.bincount(pairs[:, 1] - self.first_object_id,
                           minlength=self.n_objects)[:self.n_objects] if len(pairs) else \
            np.zeros(self.n_objects, np.int64)

    def _surface_codes(self, g: np.ndarray) -> np.ndarray:
        codes = np.full(len(g), SURFACE_STATIC, np.uint8)
        codes[g == _TABLE_ID] = SURFACE_TABLE
        codes[g == _FLOOR_ID] = SURFACE_FLOOR
        codes[g == -1] = SURFACE_VIEW_EXTRA
        codes[g >= self.first_object_id] = SURFACE_OBJECT
        return codes

    def _albedo(self, points: np.ndarray, g: np.ndarray, prim: np.ndarray,
                extra_rgb: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n, 3) albedo, (n,) specular strength, (n,) dropout chance of the hit pixels."""
        look = self.look
        albedo = np.empty((len(g), 3), np.float32)
        albedo[:] = look.floor_rgb
        specular, dropout = np.zeros(len(g), np.float32), np.zeros(len(g), np.float32)
        on_table = g == _TABLE_ID
        albedo[on_table] = lookup_texture(look.table_texture, points[on_table],
                                          self.cfg.table_size_m[:2])
        for s, rgb in enumerate(look.statics_rgb):
            albedo[g == 2 + s] = rgb
        albedo[g == -1] = extra_rgb if extra_rgb is not None else 0.3
        for k, material in enumerate(look.materials):
            sel = np.flatnonzero(g == self.first_object_id + k)
            if not len(sel):
                continue
            if material.kind == "native" and look.face_rgb[k] is not None:
                albedo[sel] = look.face_rgb[k][prim[sel]] / np.float32(255.0)
            elif material.kind == "pattern":
                pts = points[sel] @ look.object_from_table[k][:3, :3].T.astype(np.float32) \
                    + look.object_from_table[k][:3, 3].astype(np.float32)
                albedo[sel] = pattern_albedo(material, pts)
            elif material.kind == "table":
                albedo[sel] = lookup_texture(look.table_texture, points[sel],
                                             self.cfg.table_size_m[:2])
            else:
                albedo[sel] = material.rgb
            specular[sel], dropout[sel] = material.specular, material.dropout
        return albedo, specular, dropout

    def _shade(self, rays, t_hit, g, prim, normals, extra_rgb):
        """(n, 3) colour in [0, ~1] and (n,) dropout chance of the n hit pixels; rays (n, 6)
        table frame, t_hit (n,), g (n,) geometry ids, prim (n,) triangle ids, normals (n, 3)."""
        light = self.look.lighting
        light_dir = light.direction_table.astype(np.float32)
        dirs = rays[:, 3:]
        facing = np.einsum("ij,ij->i", normals, dirs) > 0
        normals = np.where(facing[:, None], -normals, normals)  # light the side the camera sees
        points = rays[:, :3] + t_hit[:, None] * dirs  # (n, 3) table frame
        albedo, specular, dropout = self._albedo(points, g, prim, extra_rgb)
        diffuse = np.clip(normals @ light_dir, 0.0, None)
        lit = np.flatnonzero(diffuse > 0)
        if len(lit):
            shadow_rays = np.empty((len(lit), 6), np.float32)
            shadow_rays[:, :3] = points[lit] + 1e-4 * normals[lit]
            shadow_rays[:, 3:] = light_dir
            blocked = np.isfinite(self.scene.cast_rays(
                o3d.core.Tensor(shadow_rays), nthreads=1)["t_hit"].numpy())
            diffuse[lit[blocked]] *= _SHADOW_FACTOR
        intensity = light.ambient + light.key * diffuse
        color = albedo * intensity[:, None]
        shiny = np.flatnonzero(specular > 0)
        if len(shiny):
            view = -dirs[shiny] / np.linalg.norm(dirs[shiny], axis=1, keepdims=True)
            half = view + light_dir
            half /= np.linalg.norm(half, axis=1, keepdims=True)
            ids = g[shiny] - self.first_object_id
            power = np.array([self.look.materials[i].shininess for i in ids], np.float32)
            highlight = np.clip(np.einsum("ij,ij->i", normals[shiny], half), 0, 1) ** power
            highlight *= (diffuse[shiny] > 0.1 * light.key)
            color[shiny] += (specular[shiny] * light.key * highlight)[:, None]
            # dark materials drop everywhere; shiny ones where the highlight saturates
            keep_dark = np.array([self.look.materials[i].kind == "dark" for i in ids])
            dropout[shiny] = np.where(keep_dark, dropout[shiny],
                                      dropout[shiny] * (highlight > 0.35))
        return color * light.tint, dropout
