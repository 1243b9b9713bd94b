"""Colour and depth from a scene camera by MuJoCo's own ray casting (mj_multiRay), no OpenGL.

A build's preview and fidelity check need one colour and one depth view from input_camera.
MuJoCo intersects its own geoms (meshes and exact primitives), so the depth equals an OSMesa
render's to float32 precision (tests/sim/test_raycast.py), and a build needs no GL: no
PyOpenGL import (0.2-0.3 s), no GL context, no libosmesa, and 640x480 costs ~0.1 s instead of
OSMesa's ~0.35 s. The colour is flat-shaded (a light at the camera, no shadows): the preview
shows which geometry is where, not a photoreal image.
"""
from __future__ import annotations

import mujoco
import numpy as np

from real2sim.errors import SimulationError

VISUAL_GROUP = 2
COLLISION_GROUP = 3
HIDDEN_GROUP = 5  # a geom group no view shows
VISIBLE_GROUPS = (0, VISUAL_GROUP)  # the ungrouped floor and table, and the visual meshes
AMBIENT = 0.35  # share of a surface's colour lit when it faces away from the camera
NO_HIT_RGB = np.zeros(3)


def far_clip_m(model: mujoco.MjModel) -> float:
    """The far clip distance (m): a view's depth where it sees nothing."""
    return float(model.vis.map.zfar * model.stat.extent)


def camera_pixel_rays(model: mujoco.MjModel, data: mujoco.MjData, camera_id: int, width: int,
                      height: int) -> tuple[np.ndarray, np.ndarray]:
    """The camera's centre (3,) and one ray per pixel (H * W, 3), row-major, in the world
    frame, scaled so that a ray's parameter is the depth along the viewing axis (metres).

    Intrinsics as MuJoCo's renderer uses them: focal length and principal offset from the
    sensor size when the camera has one (scaled to width x height), else fovy with square
    pixels and the principal point at the image centre.
    """
    sensor = model.cam_sensorsize[camera_id]
    if sensor[0] > 0 and sensor[1] > 0:
        focal, offset = model.cam_intrinsic[camera_id, :2], model.cam_intrinsic[camera_id, 2:]
        fx, fy = focal[0] / sensor[0] * width, focal[1] / sensor[1] * height
        # MuJoCo's principal offset moves the image content the other way from OpenCV's cx
        cx = (width - 1) / 2 - offset[0] / sensor[0] * width
        cy = (height - 1) / 2 - offset[1] / sensor[1] * height
    else:
        fy = fx = height / (2 * np.tan(np.radians(model.cam_fovy[camera_id]) / 2))
        cx, cy = (width - 1) / 2, (height - 1) / 2
    u, v = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    # MuJoCo cameras look along -z with y up
    rays_cam = np.stack([(u - cx) / fx, -(v - cy) / fy, -np.ones_like(u)], axis=-1)  # (H, W, 3)
    world_from_cam = data.cam_xmat[camera_id].reshape(3, 3)
    return data.cam_xpos[camera_id].copy(), rays_cam.reshape(-1, 3) @ world_from_cam.T


def _cast(model, data, origin, rays, groups) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Geom id (-1 none), distance and unit normal of each ray's first hit."""
    n = len(rays)
    geom, dist, normal = np.empty(n, np.int32), np.empty(n), np.empty((n, 3))
    mask = np.zeros(mujoco.mjNGROUP, np.uint8)
    mask[list(groups)] = 1
    mujoco.mj_multiRay(model, data, origin, np.ascontiguousarray(rays).reshape(-1), mask, 1, -1,
                       geom, dist, normal.reshape(-1), n, far_clip_m(model))
    return geom, dist, normal


def geom_colours(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom, 3) float in [0, 1]: each geom's material colour, or its rgba without one."""
    rgb = model.geom_rgba[:, :3].astype(float)
    with_material = model.geom_matid >= 0
    if model.nmat and with_material.any():
        rgb[with_material] = model.mat_rgba[model.geom_matid[with_material], :3]
    return rgb


def cast_camera(model: mujoco.MjModel, data: mujoco.MjData, camera: str, width: int, height: int,
                color: bool = True, depth: bool = True, hidden_in_depth: tuple[int, ...] = ()
                ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """render_camera's outputs by ray casting: rgb (H, W, 3) uint8 and depth_m (H, W) float32
    (metres along the viewing axis; the far clip distance where nothing is hit), each None
    when not asked for. Visual geoms and the ungrouped floor are seen, collision hulls not.
    hidden_in_depth: geom ids left out of the depth only (the rays that hit them first are
    cast again without them)."""
    camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if camera_id < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise SimulationError(f"camera '{camera}' is not in the model; cameras: {names}")
    origin, rays = camera_pixel_rays(model, data, camera_id, int(width), int(height))
    geom, dist, normal = _cast(model, data, origin, rays, VISIBLE_GROUPS)
    rgb = depth_m = None
    if color:
        unit = rays / np.linalg.norm(rays, axis=1, keepdims=True)
        light = AMBIENT + (1 - AMBIENT) * np.abs(np.einsum("ij,ij->i", normal, unit))
        shaded = geom_colours(model)[np.maximum(geom, 0)] * light[:, None]
        shaded[geom < 0] = NO_HIT_RGB
        rgb = np.round(np.clip(shaded, 0, 1) * 255).astype(np.uint8).reshape(height, width, 3)
    if depth:
        far_m = far_clip_m(model)
        dist = np.where(geom >= 0, dist, far_m)
        again = np.flatnonzero(np.isin(geom, hidden_in_depth))
        if len(again):
            saved = model.geom_group[list(hidden_in_depth)].copy()
            model.geom_group[list(hidden_in_depth)] = HIDDEN_GROUP
            try:
                geom2, dist2, _ = _cast(model, data, origin, rays[again], VISIBLE_GROUPS)
            finally:
                model.geom_group[list(hidden_in_depth)] = saved
            dist[again] = np.where(geom2 >= 0, dist2, far_m)
        depth_m = dist.astype(np.float32).reshape(height, width)
    return rgb, depth_m
