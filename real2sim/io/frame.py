"""Load one registered RGB-D frame: colour, depth, intrinsics and optional extrinsics."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from real2sim.config import InputConfig
from real2sim.errors import ConfigError, DepthError, InputFileError
from real2sim.io.camera import find_camera_file, load_extrinsics, load_intrinsics, read_depth_scale
from real2sim.io.images import check_depth_scale, load_color, load_depth
from real2sim.types import CameraIntrinsics, RGBDFrame

MIN_VALID_FRACTION = 0.01  # below this share of pixels with depth nothing can be segmented


def _check_input_config(cfg: InputConfig) -> None:
    if not 0.0 <= cfg.min_depth_m < cfg.max_depth_m:
        raise ConfigError(f"input.min_depth_m ({cfg.min_depth_m}) and input.max_depth_m "
                          f"({cfg.max_depth_m}) must satisfy 0 <= min < max")
    if cfg.max_image_side_px < 1:
        raise ConfigError(f"input.max_image_side_px ({cfg.max_image_side_px}) must be >= 1")


def choose_downsample_factor(height: int, width: int, max_side_px: int) -> int:
    """The smallest integer factor f with max(height, width) // f <= max_side_px."""
    return max(1, math.ceil(max(height, width) / max_side_px))


def downsample_color(color: np.ndarray, factor: int) -> np.ndarray:
    """Area average of factor x factor blocks.

    color: (H, W, 3) uint8 with H and W multiples of `factor`. Returns (H/f, W/f, 3) uint8,
    rounded half up.
    """
    h, w = color.shape[0] // factor, color.shape[1] // factor
    blocks = color.reshape(h, factor, w, factor, 3).astype(np.uint32)  # (h, f, w, f, 3)
    total = blocks.sum(axis=(1, 3))
    count = factor * factor
    return ((total + count // 2) // count).astype(np.uint8)


def downsample_depth(depth_m: np.ndarray, factor: int) -> np.ndarray:
    """Minimum valid depth of each factor x factor block, 0 when the whole block is invalid.

    The nearest surface wins so that invalid zeros never drag depth towards the camera and
    edges are not averaged into flying pixels between object and table.
    depth_m: (H, W) float32 metres, 0 invalid; H and W multiples of `factor`.
    Returns (H/f, W/f) float32.
    """
    h, w = depth_m.shape[0] // factor, depth_m.shape[1] // factor
    blocks = depth_m.reshape(h, factor, w, factor).transpose(0, 2, 1, 3).reshape(h, w, -1)
    nearest = np.where(blocks > 0, blocks, np.inf).min(axis=2)
    return np.where(np.isfinite(nearest), nearest, 0.0).astype(np.float32)


def _reduce_frame(color: np.ndarray, depth_m: np.ndarray, intr: CameraIntrinsics,
                  factor: int, where: Path) -> tuple[np.ndarray, np.ndarray, CameraIntrinsics]:
    """Crop to multiples of `factor` (right and bottom edge) and down-sample all three."""
    height, width = depth_m.shape
    h, w = height // factor, width // factor
    if h == 0 or w == 0:
        raise InputFileError(f"{where}: image {width}x{height} is too thin to reduce by "
                             f"{factor} to fit input.max_image_side_px; crop it first")
    # Cropping right/bottom pixels leaves fx, fy, cx, cy unchanged; only the size shrinks.
    cropped = CameraIntrinsics(intr.fx, intr.fy, intr.cx, intr.cy, w * factor, h * factor)
    return (downsample_color(color[:h * factor, :w * factor], factor),
            downsample_depth(depth_m[:h * factor, :w * factor], factor),
            cropped.scaled(w, h))


def clip_depth_range(depth_m: np.ndarray, cfg: InputConfig) -> np.ndarray:
    """depth_m (H, W) metres with depth outside [cfg.min_depth_m, cfg.max_depth_m] set to 0
    (invalid), in place; also what the evaluator applies to rendered views, so it scores the
    input a build from files sees."""
    depth_m[(depth_m < cfg.min_depth_m) | (depth_m > cfg.max_depth_m)] = 0.0
    return depth_m


def load_frame(color_path: str | Path, depth_path: str | Path, camera: str | None,
               extrinsics: str | None, cfg: InputConfig, depth_scale: float | None = None
               ) -> RGBDFrame:
    """Read and check one registered RGB-D frame.

    camera: intrinsics file, preset name or None (camera.json / intrinsics.json beside the
    colour image); extrinsics: file of the camera pose in the user's frame (scene_from_cam;
    the file format keeps the name world_from_camera) or None.
    depth_scale precedence: the `depth_scale` argument, then the camera file's `depth_scale`,
    then `cfg.depth_scale`.
    Depth outside [cfg.min_depth_m, cfg.max_depth_m] becomes 0 (invalid); fewer than 1 % valid
    pixels is a DepthError.
    Large inputs: when max(H, W) > cfg.max_image_side_px the frame is reduced by the smallest
    integer factor f that fits. The right/bottom H % f rows and W % f columns are cropped,
    colour is area-averaged, depth takes the nearest valid depth of each f x f block (never
    mixing in invalid zeros), intrinsics are scaled to match and `downsample_factor` = f.
    """
    _check_input_config(cfg)
    color_path, depth_path = Path(color_path), Path(depth_path)
    color = load_color(color_path)
    height, width = color.shape[:2]
    intr = load_intrinsics(camera, color_path, width, height)
    if depth_scale is None:
        camera_file = find_camera_file(camera, color_path)
        depth_scale = read_depth_scale(camera_file) if camera_file is not None else None
    scale = check_depth_scale(cfg.depth_scale if depth_scale is None else depth_scale)
    depth_m = load_depth(depth_path, scale)
    if depth_m.shape != (height, width):
        raise InputFileError(
            f"{color_path} is {width}x{height} but {depth_path} is {depth_m.shape[1]}x"
            f"{depth_m.shape[0]}; colour and depth must be registered and the same size")
    depth_m = clip_depth_range(depth_m, cfg)
    valid_fraction = float((depth_m > 0).mean())
    if valid_fraction < MIN_VALID_FRACTION:
        raise DepthError(
            f"{depth_path}: only {100 * valid_fraction:.2f}% of pixels have depth within "
            f"[{cfg.min_depth_m:g}, {cfg.max_depth_m:g}] m (need {100 * MIN_VALID_FRACTION:g}%)"
            f" with depth scale {scale:g}; check --depth-scale or input.min_depth_m / "
            "input.max_depth_m in the config")
    scene_from_cam = load_extrinsics(extrinsics) if extrinsics is not None else None
    factor = choose_downsample_factor(height, width, cfg.max_image_side_px)
    if factor > 1:
        color, depth_m, intr = _reduce_frame(color, depth_m, intr, factor, color_path)
    return RGBDFrame(color=color, depth_m=depth_m, intrinsics=intr, scene_from_cam=scene_from_cam,
                     downsample_factor=factor)
