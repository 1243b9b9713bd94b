"""Depth image -> camera-frame point cloud (OpenCV pinhole: x right, y down, z forward)."""
from __future__ import annotations

import numpy as np

from real2sim.errors import DepthError
from real2sim.types import CameraIntrinsics, RGBDFrame


def backproject_pixels(depth_m: np.ndarray, intrinsics: CameraIntrinsics
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Lift the valid pixels of an (H, W) depth image (metres) to camera-frame points.

    Returns points_cam (N, 3) float64 metres and pixel_indices (N,) int64 flat, ascending
    (row-major) indices into the image. A pixel is valid when its depth is finite and > 0.
    The one back-projection of the project: inference (backproject_depth) and the training
    data (train/data.py, synth depth without an RGBDFrame) both call it.
    """
    k = intrinsics
    w = depth_m.shape[1]
    flat_depth = np.asarray(depth_m).reshape(-1).astype(np.float64)
    pixel_indices = np.flatnonzero(np.isfinite(flat_depth) & (flat_depth > 0)).astype(np.int64)
    z = flat_depth[pixel_indices]
    v, u = np.divmod(pixel_indices, w)
    x = (u - k.cx) * z / k.fx
    y = (v - k.cy) * z / k.fy
    return np.stack([x, y, z], axis=1), pixel_indices


def backproject_depth(frame: RGBDFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lift every valid depth pixel to a 3D point in the camera frame.

    Returns
      points_cam: (N, 3) float64, camera frame, metres.
      colors: (N, 3) float64 RGB in [0, 1].
      pixel_indices: (N,) int64 flat indices into the (H, W) image, ascending (row-major).
    A pixel is valid when its depth is finite and > 0.
    """
    depth_m = np.asarray(frame.depth_m)
    if depth_m.ndim != 2:
        raise DepthError(f"depth_m has shape {depth_m.shape}; expected (H, W). "
                         "Pass a single-channel depth image.")
    h, w = depth_m.shape
    color = np.asarray(frame.color)
    if color.shape[:2] != (h, w):
        raise DepthError(f"colour image is {color.shape[:2]} but depth is {(h, w)}; "
                         "colour and depth must be registered at the same resolution.")
    points_cam, pixel_indices = backproject_pixels(depth_m, frame.intrinsics)
    colors = color.reshape(-1, 3)[pixel_indices].astype(np.float64) / 255.0
    return points_cam, colors, pixel_indices


def project_points(points_cam: np.ndarray, frame: RGBDFrame) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection of (N, 3) camera-frame points to pixel coordinates.

    Returns (u, v): (N,) float64 column and row; points with z <= 0 get NaN.
    """
    k = frame.intrinsics
    z = points_cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(z > 0, k.fx * points_cam[:, 0] / z + k.cx, np.nan)
        v = np.where(z > 0, k.fy * points_cam[:, 1] / z + k.cy, np.nan)
    return u, v
