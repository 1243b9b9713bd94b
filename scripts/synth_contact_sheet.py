"""docs/synth_layouts.png: one view of each synthetic layout (colour, depth, instance masks).

    .venv/bin/python scripts/synth_contact_sheet.py [--out docs/synth_layouts.png]
        [--meshes ../shared/data/meshes ../shared/data/meshes_extra] [--seed 3]
Layout i is scene 0 of a one-scene data set with seed `seed + i` (edge: + 10 k, the first
whose view shows the gripper).
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from real2sim.synth.config import LAYOUTS, SynthConfig
from real2sim.synth.dataset import load_dataset
from real2sim.synth.generate import generate_dataset

ROOT = Path(__file__).resolve().parents[1]
TILE_W, TILE_H = 320, 240


def _tile(image: np.ndarray) -> Image.Image:
    img = Image.fromarray(image)
    img.thumbnail((TILE_W, TILE_H))
    canvas = Image.new("RGB", (TILE_W, TILE_H), (255, 255, 255))
    canvas.paste(img, ((TILE_W - img.width) // 2, (TILE_H - img.height) // 2))
    return canvas


def _depth_rgb(depth_m: np.ndarray) -> np.ndarray:
    valid = depth_m > 0
    lo, hi = (np.percentile(depth_m[valid], [2, 98]) if valid.any() else (0.0, 1.0))
    norm = np.clip((depth_m - lo) / max(hi - lo, 1e-6), 0, 1)
    rgb = (np.stack([norm, 1 - np.abs(norm - 0.5) * 2, 1 - norm], -1) * 255).astype(np.uint8)
    rgb[~valid] = 0
    return rgb


def _mask_rgb(masks: np.ndarray) -> np.ndarray:
    palette = np.random.default_rng(0).integers(60, 255, size=(256, 3)).astype(np.uint8)
    palette[0] = 0
    return palette[masks]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "synth_layouts.png")
    parser.add_argument("--meshes", nargs="*", default=[str(ROOT.parent / "shared" / "data" / d)
                                                        for d in ("meshes", "meshes_extra")])
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    meshes = tuple(d for d in args.meshes if Path(d).is_dir())
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, layout in enumerate(LAYOUTS):
            cfg = SynthConfig(layout=layout, meshes_dirs=meshes, workers=1)
            for attempt in range(8):  # edge: the first seed whose view shows the gripper
                seed = args.seed + i + 10 * attempt
                scene = load_dataset(generate_dataset(Path(tmp) / f"{layout}{attempt}", 1, 1,
                                                      seed, cfg)).load_scene(0)
                if layout != "edge" or scene.views[0].extra.get("gripper"):
                    break
            view = scene.views[0]
            row = Image.new("RGB", (3 * TILE_W, TILE_H + 22), (255, 255, 255))
            for c, image in enumerate([view.color, _depth_rgb(view.depth_m),
                                       _mask_rgb(view.masks.astype(np.uint8))]):
                row.paste(_tile(image), (c * TILE_W, 22))
            cam = view.extra
            ImageDraw.Draw(row).text((4, 4), (
                f"{layout} (seed {seed}): {len(scene.objects)} objects, {cam.get('sensor')}, elev. "
                f"{np.degrees(cam.get('elevation_rad', 0)):.0f} deg, roll "
                f"{np.degrees(cam.get('roll_rad', 0)):.0f} deg   |   depth   |   instance masks "
                "(0 = background)"), fill=(0, 0, 0))
            rows.append(row)
    sheet = Image.new("RGB", (3 * TILE_W, sum(r.height for r in rows)), (255, 255, 255))
    for i, row in enumerate(rows):
        sheet.paste(row, (0, i * row.height))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    # 256 colours keep the file ~4x smaller; the tiles stay readable
    sheet.quantize(colors=256, method=Image.Quantize.MEDIANCUT,
                   dither=Image.Dither.NONE).save(args.out, optimize=True)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
