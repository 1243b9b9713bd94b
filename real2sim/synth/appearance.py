"""Appearance of synthetic scenes: table textures, object materials, lighting.

Colour must not be a free segmentation cue, so a scene mixes (weights cfg.material_mix):
- solid: one palette colour; native: the library mesh's baked colours (labels, prints);
- pattern: two colours in stripes or a label band in the object frame;
- table: the table's own texture, looked up where the object stands (camouflage);
- dark: near-black albedo; its depth drops out (sensor dark_dropout), like black plastic;
- shiny: a strong specular highlight; depth drops where the highlight is bright.
Tables are wood, stripes, checker, print (blobs) or plain on a laminate or wood tone; the
light's direction, strength and colour change per scene, the exposure per view.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from real2sim.synth.config import MATERIALS, SynthConfig

TEXEL_M = 0.0015  # table texture resolution (~1 px at 0.9 m)
TABLE_TEXTURES = ("wood", "stripes", "checker", "print", "plain")
# table-top base tones (linear 0-1): white / grey / black laminate, beige, oak, walnut, blue-grey
TABLE_TONES = np.array([[0.85, 0.85, 0.82], [0.55, 0.56, 0.57], [0.12, 0.12, 0.13],
                        [0.78, 0.7, 0.55], [0.66, 0.5, 0.33], [0.36, 0.25, 0.17],
                        [0.42, 0.48, 0.55]], np.float32)
# YCB-like base colours (8-bit RGB): red, yellow, blue, green, white, brown, orange, ...
PALETTE = np.array([[200, 40, 35], [235, 200, 40], [40, 80, 180], [50, 150, 70],
                    [225, 225, 215], [130, 85, 50], [235, 120, 30], [120, 50, 140],
                    [40, 40, 45], [90, 170, 200], [210, 110, 150], [160, 160, 160]])


@dataclass(frozen=True)
class Material:
    """kind: one of MATERIALS; rgb: (3,) float32 base albedo in [0, 1]; rgb2: second pattern
    colour; pattern: "stripes_z" | "stripes_x" | "band" | ""; period_m; specular: strength
    in [0, 1]; shininess: Blinn-Phong exponent; dropout: chance a pixel reads no depth."""

    kind: str
    rgb: np.ndarray
    rgb2: np.ndarray
    pattern: str = ""
    period_m: float = 0.02
    specular: float = 0.0
    shininess: float = 40.0
    dropout: float = 0.0


@dataclass(frozen=True)
class Lighting:
    """direction_table: (3,) unit vector towards the light; ambient, key: intensities;
    tint: (3,) colour of the light."""

    direction_table: np.ndarray
    ambient: float
    key: float
    tint: np.ndarray


def sample_lighting(rng: np.random.Generator) -> Lighting:
    azimuth, elevation = rng.uniform(0, 2 * np.pi), np.deg2rad(rng.uniform(25, 85))
    direction = np.array([np.cos(elevation) * np.cos(azimuth),
                          np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
    warm = rng.uniform(-1, 1)
    tint = np.array([1 + 0.08 * warm, 1.0, 1 - 0.08 * warm]) * rng.uniform(0.9, 1.1, 3) ** 0.3
    return Lighting(direction.astype(np.float32), float(rng.uniform(0.2, 0.5)),
                    float(rng.uniform(0.6, 1.15)), tint.astype(np.float32))


def sample_materials(rng: np.random.Generator, n_objects: int, has_native: list[bool],
                     dark_dropout: float, cfg: SynthConfig) -> list[Material]:
    """One material per object; "native" falls back to "solid" for meshes without colours."""
    weights = np.asarray(cfg.material_mix, float)
    order = rng.permutation(len(PALETTE))
    materials = []
    for k in range(n_objects):
        kind = MATERIALS[int(rng.choice(len(MATERIALS), p=weights / weights.sum()))]
        if kind == "native" and not has_native[k]:
            kind = "solid"
        rgb = _jitter(rng, PALETTE[order[k % len(PALETTE)]])
        rgb2 = _jitter(rng, PALETTE[order[(k + 5) % len(PALETTE)]])
        if kind == "pattern":
            pattern = ("stripes_z", "stripes_x", "band")[int(rng.integers(3))]
            materials.append(Material(kind, rgb, rgb2, pattern, float(rng.uniform(.008, .03))))
        elif kind == "dark":
            grey = np.float32(rng.uniform(0.02, 0.07))
            materials.append(Material(kind, np.full(3, grey, np.float32), rgb2, specular=0.1,
                                      dropout=float(dark_dropout * rng.uniform(0.6, 1.0))))
        elif kind == "shiny":
            materials.append(Material(kind, rgb, rgb2, specular=float(rng.uniform(0.6, 1.0)),
                                      shininess=float(rng.uniform(30, 90)), dropout=0.9))
        else:
            materials.append(Material(kind, rgb, rgb2))
    return materials


def _jitter(rng: np.random.Generator, rgb: np.ndarray) -> np.ndarray:
    return (np.clip(rgb + rng.integers(-15, 16, size=3), 0, 255) / 255.0).astype(np.float32)


def pattern_albedo(material: Material, points_object: np.ndarray) -> np.ndarray:
    """(N, 3) albedo of a pattern material at points in the object frame (metres)."""
    axis = 0 if material.pattern == "stripes_x" else 2
    coord = points_object[:, axis]
    if material.pattern == "band":
        second = np.abs(coord) < material.period_m
    else:
        second = np.floor(coord / material.period_m).astype(np.int64) % 2 == 1
    return np.where(second[:, None], material.rgb2, material.rgb).astype(np.float32)


def make_table_texture(rng: np.random.Generator, size_m: tuple[float, float]) -> np.ndarray:
    """(Ty, Tx, 3) float32 albedo over the table top at TEXEL_M per texel, kind drawn from
    TABLE_TEXTURES."""
    sx, sy = size_m
    x = np.arange(int(np.ceil(sx / TEXEL_M)), dtype=np.float32) * TEXEL_M
    y = np.arange(int(np.ceil(sy / TEXEL_M)), dtype=np.float32) * TEXEL_M
    xx, yy = np.meshgrid(x, y)
    kind = TABLE_TEXTURES[int(rng.integers(len(TABLE_TEXTURES)))]
    base = np.clip(TABLE_TONES[int(rng.integers(len(TABLE_TONES)))]
                   * rng.uniform(0.9, 1.1, 3), 0, 1).astype(np.float32)
    other = rng.uniform(0.15, 0.9, 3).astype(np.float32)  # prints and stripes: any colour
    if kind == "wood":
        return _wood(rng, xx, yy)
    if kind == "stripes":
        period = rng.uniform(0.01, 0.06)
        mask = np.floor((xx * np.cos(1.0) + yy * np.sin(1.0)) / period) % 2 == 1
    elif kind == "checker":
        period = rng.uniform(0.02, 0.08)
        mask = (np.floor(xx / period) + np.floor(yy / period)) % 2 == 1
    elif kind == "print":
        low = rng.random((int(sy / 0.02) + 2, int(sx / 0.02) + 2))
        mask = low[(yy / 0.02).astype(int), (xx / 0.02).astype(int)] > 0.6
    else:
        mask = np.zeros_like(xx, bool)
    tone = 1.0 + 0.03 * np.sin(2 * np.pi * xx / 0.37) * np.sin(2 * np.pi * yy / 0.29)
    return (np.where(mask[..., None], other, base) * tone[..., None]).astype(np.float32)


def _wood(rng: np.random.Generator, xx: np.ndarray, yy: np.ndarray) -> np.ndarray:
    """Grain stripes along x that wobble, a fine streak and a per-plank tint."""
    p = rng.uniform(0, 2 * np.pi, size=3).astype(np.float32)
    wobble = 0.015 * np.sin(7.0 * xx + p[0]) + 0.004 * np.sin(23.0 * xx + p[1])
    grain = np.sin(2 * np.pi * (yy + wobble) / 0.028 + p[2]) ** 3  # ~3 cm soft stripes
    streak = np.sin(2 * np.pi * (yy + 0.3 * wobble) / 0.0071)
    plank = rng.uniform(0.92, 1.05, size=int(yy.max() / 0.12) + 2)[(yy / 0.12).astype(int)]
    tone = (0.9 + 0.07 * grain + 0.015 * streak) * plank
    rgb = np.array([0.62, 0.44, 0.27]) * rng.uniform(0.6, 1.2)
    return (rgb[None, None, :] * tone[..., None]).astype(np.float32)


def lookup_texture(texture: np.ndarray, points_table: np.ndarray,
                   size_m: tuple[float, float]) -> np.ndarray:
    """(N, 3) texture colour at the xy of points in the table frame (nearest texel)."""
    sx, sy = size_m
    col = ((points_table[:, 0] + sx / 2) / TEXEL_M).astype(np.int64)
    row = ((points_table[:, 1] + sy / 2) / TEXEL_M).astype(np.int64)
    return texture[np.clip(row, 0, texture.shape[0] - 1), np.clip(col, 0, texture.shape[1] - 1)]
