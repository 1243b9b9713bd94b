"""RealSense-like corruption of a clean depth image; every part has its own config switch.

Order: edge artefacts (need the clean discontinuities), axial noise, holes, quantisation.
Each part draws from its own random stream (spawned from one seed), so switching one part
off leaves the random choices of the others unchanged.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from real2sim.synth.config import SynthConfig


def corrupt_depth(depth_m: np.ndarray, fx: float, seed: int | np.random.SeedSequence,
                  cfg: SynthConfig, dropout: np.ndarray | None = None) -> np.ndarray:
    """depth_m: (H, W) float32 metres, 0 = no data -> corrupted (H, W) float32 copy.

    fx: focal length in pixels (sets the disparity quantisation step). dropout: (H, W)
    float32 chance per pixel that the material loses it (dark / shiny), applied as blotches
    after the holes; depth nearer than cfg.min_range_m reads 0 (sensor minimum range).
    """
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    # children by explicit spawn keys: SeedSequence.spawn() would mutate `seed`
    streams = [np.random.default_rng(np.random.SeedSequence(
        root.entropy, spawn_key=(*root.spawn_key, i))) for i in range(4)]
    out = np.asarray(depth_m, np.float32).copy()
    if cfg.min_range_m > 0:
        out[out < cfg.min_range_m] = 0.0
    if cfg.noise_edges:
        out = add_edge_artefacts(out, streams[0], cfg)
    if cfg.noise_axial:
        out = add_axial_noise(out, streams[1], cfg)
    if cfg.noise_holes:
        out = add_holes(out, streams[2], cfg)
    if dropout is not None and cfg.noise_holes:
        out = add_material_dropout(out, dropout, streams[3])
    if cfg.noise_quantise:
        out = quantise_depth(out, fx, cfg)
    return out


def find_depth_edges(depth_m: np.ndarray, jump_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixels next to a depth jump larger than jump_m x depth (relative, as stereo error is).

    Returns (edge (H, W) bool, far_m (H, W) float32 the largest neighbouring depth).
    Pixels bordering no-data count as edges too (RealSense loses them first).
    """
    valid = depth_m > 0
    far = ndimage.maximum_filter(depth_m, size=3, mode="nearest")
    near = ndimage.minimum_filter(np.where(valid, depth_m, np.inf), size=3, mode="nearest")
    jump = (far - near) > jump_m * np.maximum(depth_m, 1e-6)
    edge = valid & (jump | ~ndimage.binary_erosion(valid, iterations=1, border_value=1))
    return edge, far.astype(np.float32)


def add_edge_artefacts(depth_m: np.ndarray, rng: np.random.Generator,
                       cfg: SynthConfig) -> np.ndarray:
    """Edge pixels read 0 (edge_drop_prob) or a flying depth between the two sides
    (edge_flying_prob); others keep their depth. Only edge pixels change."""
    edge, far = find_depth_edges(depth_m, cfg.edge_jump_m)
    draw = rng.random(depth_m.shape)
    mix = rng.random(depth_m.shape).astype(np.float32)
    out = depth_m.copy()
    drop = edge & (draw < cfg.edge_drop_prob)
    fly = edge & ~drop & (draw < cfg.edge_drop_prob + cfg.edge_flying_prob)
    out[fly] = depth_m[fly] + mix[fly] * (far[fly] - depth_m[fly])
    out[drop] = 0.0
    return out


def add_axial_noise(depth_m: np.ndarray, rng: np.random.Generator,
                    cfg: SynthConfig) -> np.ndarray:
    """Gaussian noise with std axial_coeff_per_m x depth^2 on valid pixels (zeros stay 0)."""
    valid = depth_m > 0
    noise = rng.standard_normal(depth_m.shape).astype(np.float32)
    std = np.float32(cfg.axial_coeff_per_m) * depth_m * depth_m + np.float32(cfg.axial_const_m)
    out = np.where(valid, depth_m + noise * std, 0.0).astype(np.float32)
    return np.where(valid, np.maximum(out, 1e-4), 0.0).astype(np.float32)


def add_holes(depth_m: np.ndarray, rng: np.random.Generator, cfg: SynthConfig) -> np.ndarray:
    """Zero out a Poisson number of random ellipses (sizes scaled from 640x480)."""
    h, w = depth_m.shape
    scale = w / 640.0
    n_holes = int(rng.poisson(cfg.holes_per_image * (h * w) / (640.0 * 480.0)))
    out = depth_m.copy()
    rows, cols = np.ogrid[:h, :w]
    for _ in range(n_holes):
        cy, cx = rng.uniform(0, h), rng.uniform(0, w)
        ay, ax = rng.uniform(*cfg.hole_radius_px, size=2) * scale
        angle = rng.uniform(0, np.pi)
        c, s = np.cos(angle), np.sin(angle)
        dy, dx = rows - cy, cols - cx
        u, v = (c * dx + s * dy) / max(ax, 0.5), (-s * dx + c * dy) / max(ay, 0.5)
        out[u * u + v * v <= 1.0] = 0.0
    return out


def add_material_dropout(depth_m: np.ndarray, dropout: np.ndarray,
                         rng: np.random.Generator) -> np.ndarray:
    """Zero pixels where a smooth random field (blotches ~8 px) falls below `dropout`, so a
    dark object loses patches of its depth, not salt-and-pepper pixels."""
    h, w = depth_m.shape
    coarse = rng.random((h // 8 + 2, w // 8 + 2)).astype(np.float32)
    field = ndimage.zoom(coarse, 8, order=1)[:h, :w]
    field = field + 0.15 * rng.random((h, w), dtype=np.float32)  # ragged blotch borders
    out = depth_m.copy()
    out[field / 1.15 < dropout] = 0.0
    return out


def quantise_depth(depth_m: np.ndarray, fx: float, cfg: SynthConfig) -> np.ndarray:
    """Snap to the stereo levels (disparity rounded to disparity_step_px, so the depth step
    is z^2 x step / (fx x baseline), ~1.3 mm at 0.7 m), then to whole millimetres."""
    valid = depth_m > 0
    focal_baseline = np.float32(fx * cfg.baseline_m)  # pixel metres
    step = np.float32(cfg.disparity_step_px)
    disparity = focal_baseline / np.where(valid, depth_m, 1.0)
    levels = np.maximum(np.round(disparity / step), 1.0) * step
    out = np.round(focal_baseline / levels * 1000.0) / 1000.0
    return np.where(valid, out, 0.0).astype(np.float32)
