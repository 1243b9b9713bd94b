"""Offscreen rendering from the scene's cameras and the preview image.

Headless machines need MUJOCO_GL=osmesa, and MuJoCo reads it only once, at `import mujoco`.
real2sim.native sets it (when unset, on Linux without a display) when the package is imported,
so before mujoco. When mujoco was imported earlier (MUJOCO_GL unset, so GLFW was chosen) on a
headless machine, the renderer swaps GLFW for OSMesa when it is made; a renderer that still fails raises SimulationError saying to set MUJOCO_GL=osmesa.
"""
from __future__ import annotations


import os
import sys
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from real2sim.errors import OutputError, SimulationError
from real2sim.sim.write import load_model

VISUAL_GROUP = 2
COLLISION_GROUP = 3
# Segmentation palette (Okabe-Ito, colour-blind safe), cycled by label; fixed, never random.
PALETTE = np.array([[230, 159, 0], [86, 180, 233], [0, 158, 115], [240, 228, 66],
                    [0, 114, 178], [213, 94, 0], [204, 121, 167], [120, 120, 120]], np.uint8)
INVALID_RGB = np.array([40, 40, 40], np.uint8)  # pixels with label -1 (no depth)
OVERLAY_ALPHA = 0.55


def _render_options() -> mujoco.MjvOption:
    """Show visual geoms (and the ungrouped floor), hide collision hulls."""
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[0] = 1
    option.geomgroup[VISUAL_GROUP] = 1
    option.geomgroup[COLLISION_GROUP] = 0
    return option


def _is_headless() -> bool:
    return sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """mujoco.Renderer, switching to OSMesa when mujoco was imported (before this module set
    MUJOCO_GL) with the GLFW backend on a machine without a display: GLFW cannot work there,
    and a second failed GLFW attempt can abort the process."""
    from mujoco.rendering.classic import gl_context

    chosen = getattr(gl_context, "GLContext", None)
    if _is_headless() and chosen is not None and chosen.__module__.startswith("mujoco.glfw"):
        try:
            from mujoco.osmesa import GLContext as OSMesaContext
            gl_context.GLContext = OSMesaContext
        except ImportError:
            pass  # keep GLFW; the error below tells the user what to install
    try:
        return mujoco.Renderer(model, height=int(height), width=int(width))
    except Exception as exc:  # noqa: BLE001  (GL backends raise many unrelated types)
        backend = os.environ.get("MUJOCO_GL", "<unset>")
        raise SimulationError(
            f"offscreen rendering is unavailable (MUJOCO_GL={backend}): {exc}; install "
            "libosmesa6 and set MUJOCO_GL=osmesa before starting Python") from None


def render_camera(model: mujoco.MjModel, data: mujoco.MjData, camera: str, width: int,
                  height: int) -> tuple[np.ndarray, np.ndarray]:
    """Colour and depth from the named camera.

    Returns rgb (H, W, 3) uint8 and depth_m (H, W) float32, metres along the camera's viewing
    axis (like a depth sensor); pixels that see nothing hold the far clip distance.
    Raises SimulationError when the camera is unknown or offscreen rendering is unavailable.
    """
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise SimulationError(f"camera '{camera}' is not in the model; cameras: {names}")
    # The framebuffer must hold the image; growing it on the model avoids a compile.
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), int(width))
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), int(height))
    renderer = _make_renderer(model, width, height)
    try:
        option = _render_options()
        renderer.update_scene(data, camera=camera, scene_option=option)
        rgb = renderer.render().copy()
        renderer.enable_depth_rendering()
        renderer.update_scene(data, camera=camera, scene_option=option)
        depth_m = renderer.render().astype(np.float32)
    finally:
        renderer.close()
    return rgb, depth_m


def overlay_labels(color: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: `color` with object k (label k+1) tinted by PALETTE[k % len] and
    invalid pixels (label -1) darkened; label 0 (table/background) unchanged."""
    color = np.asarray(color, dtype=np.uint8)
    labels = np.asarray(labels)
    if labels.shape != color.shape[:2]:
        raise SimulationError(f"labels {labels.shape} and photo {color.shape[:2]} differ in size; "
                              "pass the label image of this photo")
    tint = np.zeros_like(color)
    objects = labels > 0
    tint[objects] = PALETTE[(labels[objects] - 1) % len(PALETTE)]
    tint[labels < 0] = INVALID_RGB
    blend = labels != 0
    out = color.astype(np.float32)
    out[blend] = (1 - OVERLAY_ALPHA) * out[blend] + OVERLAY_ALPHA * tint[blend]
    return np.round(out).astype(np.uint8)


def write_preview(color: np.ndarray, labels: np.ndarray, render_rgb: np.ndarray,
                  path: str | Path) -> Path:
    """PNG of three panels side by side, each (H, W) of `color`: the photo, the segmentation
    over the photo, and the render from input_camera (resized to the photo if needed).

    color: (H, W, 3) uint8 RGB. labels: (H, W) int, 0 table, k+1 object k, -1 invalid.
    render_rgb: (h, w, 3) uint8.
    """
    color = np.asarray(color, dtype=np.uint8)
    height, width = color.shape[:2]
    render = Image.fromarray(np.asarray(render_rgb, dtype=np.uint8))
    if render.size != (width, height):
        render = render.resize((width, height), Image.Resampling.BILINEAR)
    panel = np.concatenate([color, overlay_labels(color, labels), np.asarray(render)], axis=1)
    path = Path(path)
    try:
        Image.fromarray(panel).save(path, format="PNG")
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the preview ({exc}); check the folder") from None
    return path


def render_scene_preview(xml_path: str | Path, color: np.ndarray, labels: np.ndarray,
                         path: str | Path, camera: str = "input_camera") -> Path:
    """Load scene.xml from disk, render `camera` at the photo's size, write the preview PNG."""
    model = load_model(xml_path)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    height, width = np.asarray(color).shape[:2]
    rgb, _ = render_camera(model, data, camera, width, height)
    return write_preview(color, labels, rgb, path)
