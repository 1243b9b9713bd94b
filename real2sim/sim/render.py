"""Offscreen rendering from the scene's cameras and the preview image.

A build's own views (render_input_views: preview and fidelity) are ray-cast without OpenGL
(sim/raycast.py); render_camera is MuJoCo's OpenGL renderer, for everything else.
Headless machines need MUJOCO_GL=osmesa, and MuJoCo reads it only once, at `import mujoco`.
real2sim.native sets it (when unset, on Linux without a display) when the package is imported,
so before mujoco. When mujoco was imported earlier (MUJOCO_GL unset, so GLFW was chosen) on a
headless machine, the renderer swaps GLFW for OSMesa when it is made; a renderer that still fails raises SimulationError saying to set MUJOCO_GL=osmesa.
"""
from __future__ import annotations


import os
import sys
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from real2sim.errors import OutputError, SimulationError
from real2sim.sim.raycast import HIDDEN_GROUP, VISIBLE_GROUPS, cast_camera
from real2sim.sim.write import load_model

# Segmentation palette (Okabe-Ito, colour-blind safe), cycled by label; fixed, never random.
PALETTE = np.array([[230, 159, 0], [86, 180, 233], [0, 158, 115], [240, 228, 66],
                    [0, 114, 178], [213, 94, 0], [204, 121, 167], [120, 120, 120]], np.uint8)
INVALID_RGB = np.array([40, 40, 40], np.uint8)  # pixels with label -1 (no depth)
OVERLAY_ALPHA = 0.55
PNG_COMPRESS_LEVEL = 3


def _render_options() -> mujoco.MjvOption:
    """Show visual geoms (and the ungrouped floor), hide collision hulls."""
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    for group in VISIBLE_GROUPS:
        option.geomgroup[group] = 1
    return option


def _is_headless() -> bool:
    return sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _gl_context_class(name: str):
    """The GLContext class of MuJoCo's backend `name` (osmesa, egl or glfw); ImportError when
    its libraries are missing."""
    if name == "osmesa":
        from mujoco.osmesa import GLContext
    elif name == "egl":
        from mujoco.egl import GLContext
    else:
        from mujoco.glfw import GLContext
    return GLContext


def _make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """mujoco.Renderer with a GL backend that can work here. Two cases need help: mujoco
    imported without one (native.load_mujoco_without_gl: load the one MUJOCO_GL names now),
    and mujoco imported (before this package set MUJOCO_GL) with GLFW on a machine without a
    display: GLFW cannot work there, and a second failed GLFW attempt can abort the process,
    so switch to OSMesa."""
    from mujoco.rendering.classic import gl_context

    chosen = getattr(gl_context, "GLContext", None)
    wanted = os.environ.get("MUJOCO_GL", "").lower().strip()
    if chosen is None or (_is_headless() and chosen.__module__.startswith("mujoco.glfw")):
        if chosen is not None or (not wanted and _is_headless()):
            wanted = "osmesa"
        try:
            gl_context.GLContext = _gl_context_class(wanted)
        except ImportError:
            pass  # the error below tells the user what to install
    try:
        return mujoco.Renderer(model, height=int(height), width=int(width))
    except Exception as exc:  # noqa: BLE001  (GL backends raise many unrelated types)
        backend = os.environ.get("MUJOCO_GL", "<unset>")
        raise SimulationError(
            f"offscreen rendering is unavailable (MUJOCO_GL={backend}): {exc}; install "
            "libosmesa6 and set MUJOCO_GL=osmesa before starting Python") from None


def render_camera(model: mujoco.MjModel, data: mujoco.MjData, camera: str, width: int,
                  height: int, color: bool = True, depth: bool = True,
                  hidden_in_depth: tuple[int, ...] = ()
                  ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Colour and depth from the named camera, from one renderer (making one costs about as
    much as a colour pass under OSMesa).

    Returns rgb (H, W, 3) uint8 and depth_m (H, W) float32, metres along the camera's viewing
    axis (like a depth sensor); pixels that see nothing hold the far clip distance. A pass
    not asked for (color / depth False) returns None. hidden_in_depth: geom ids left out of the
    depth pass only. Raises SimulationError when the camera is unknown or offscreen rendering
    is unavailable.
    """
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise SimulationError(f"camera '{camera}' is not in the model; cameras: {names}")
    # The framebuffer must hold the image; growing it on the model avoids a compile.
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), int(width))
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), int(height))
    renderer = _make_renderer(model, width, height)
    rgb = depth_m = None
    groups = {g: int(model.geom_group[g]) for g in hidden_in_depth}
    try:
        option = _render_options()
        if color:
            renderer.update_scene(data, camera=camera, scene_option=option)
            rgb = renderer.render().copy()
        if depth:
            for g in groups:
                model.geom_group[g] = HIDDEN_GROUP
            renderer.enable_depth_rendering()
            renderer.update_scene(data, camera=camera, scene_option=option)
            depth_m = renderer.render().astype(np.float32)
    finally:
        for g, group in groups.items():
            model.geom_group[g] = group
        renderer.close()
    return rgb, depth_m


@dataclass
class InputViews:
    """scene.xml loaded and seen from input_camera: the model and data at its initial state,
    rgb (H, W, 3) uint8 or None, and depth_m (H, W) float32 without the floor or None."""

    model: mujoco.MjModel
    data: mujoco.MjData
    rgb: np.ndarray | None
    depth_m: np.ndarray | None


def render_input_views(xml_path: str | Path, width: int, height: int, color: bool = True,
                       depth: bool = True, camera: str = "input_camera") -> InputViews:
    """Load scene.xml once and render what the preview (colour, with the floor) and the
    fidelity check (depth, without it) need, ray-cast by MuJoCo (sim/raycast.py: no OpenGL,
    the depth of an OSMesa render to float32 precision). The floor stands in for
    whatever is behind the table in the photo (walls, chairs): in the depth it would dominate
    the fidelity error without saying anything about the scene."""
    model = load_model(xml_path)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    rgb, depth_m = cast_camera(model, data, camera, width, height, color, depth,
                               hidden_in_depth=(floor,) if floor >= 0 else ())
    return InputViews(model, data, rgb, depth_m)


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
        # zlib level 3: a third of level 6's time (0.07 against 0.22 s for the example's
        # 1920x480 panel) for a 22 % larger file
        Image.fromarray(panel).save(path, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the preview ({exc}); check the folder") from None
    return path


def render_scene_preview(xml_path: str | Path, color: np.ndarray, labels: np.ndarray,
                         path: str | Path, camera: str = "input_camera") -> Path:
    """Load scene.xml from disk, render `camera` at the photo's size, write the preview PNG."""
    height, width = np.asarray(color).shape[:2]
    views = render_input_views(xml_path, width, height, depth=False, camera=camera)
    return write_preview(color, labels, views.rgb, path)
