"""Render the bundled example assets/examples/tabletop/ from a fixed seed.

One RealSense-like view (640x480, realistic depth noise) of 4-5 procedural objects on a
wooden table, plus ground truth in gt/ (scene.json, meshes/, masks.png). Procedural shapes
only, so the example needs no external data. Candidate scenes are tried in a fixed order
until one shows every object fully inside the image (no object touching the border) with
at least three different shape families; the same seed always picks the same scene.

    .venv/bin/python scripts/make_example.py [--out assets/examples/tabletop]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from real2sim.synth.config import SynthConfig  # noqa: E402
from real2sim.synth.dataset import load_scene_dir  # noqa: E402
from real2sim.synth.generate import format_json, generate_scene  # noqa: E402

SEED = 20240611
BORDER_MARGIN_PX = 8  # objects keep this far from the image border
MIN_VISIBLE_PX = 600  # each object shows at least this many pixels
# version 2 generator held to the version 1 example: sparse layout, D435 at 640x480, level
# images, no thin objects (the bundled example predates them)
EXAMPLE_CFG = SynthConfig(min_objects=4, max_objects=5, distance_range_m=(0.55, 0.7),
                          elevation_range_deg=(45.0, 60.0), spawn_half_extent_m=(0.14, 0.10),
                          png_compress_level=9, workers=1, layout="sparse", sensors=("d435",),
                          roll_level_fraction=1.0, roll_level_jitter_deg=0.0, thin_fraction=0.0)


def is_good_example(scene_dir: Path) -> bool:
    """Every object well visible and clear of the border; >= 4 objects of >= 4 families."""
    scene = load_scene_dir(scene_dir)
    if len(scene.objects) < 4 or len({o.kind for o in scene.objects}) < 4:
        return False
    masks = scene.views[0].masks
    inner = np.zeros_like(masks, bool)
    m = BORDER_MARGIN_PX
    inner[m:-m, m:-m] = True
    for k in range(1, len(scene.objects) + 1):
        pixels = masks == k
        if pixels.sum() < MIN_VISIBLE_PX or np.any(pixels & ~inner):
            return False
    return True


def make_example(out_dir: Path, seed: int = SEED, max_candidates: int = 200) -> int:
    """Write the example into out_dir (replacing it); returns the scene index chosen."""
    with tempfile.TemporaryDirectory() as tmp:
        for index in range(max_candidates):
            scene_dir = Path(tmp) / f"scene_{index:05d}"
            generate_scene(scene_dir, seed, index, 1, EXAMPLE_CFG)
            if is_good_example(scene_dir):
                break
            shutil.rmtree(scene_dir)
        else:
            raise SystemExit(f"no acceptable example scene in {max_candidates} candidates")
        staging = Path(tmp) / "tabletop"
        (staging / "gt").mkdir(parents=True)
        view = scene_dir / "view_00"
        for name in ("color.png", "depth.png", "camera.json"):
            shutil.copy2(view / name, staging / name)
        shutil.copy2(view / "masks.png", staging / "gt" / "masks.png")
        shutil.copytree(scene_dir / "meshes", staging / "gt" / "meshes")
        scene = json.loads((scene_dir / "scene.json").read_text())
        scene["example"] = {"seed": seed, "scene_index": index,
                            "config": dataclasses.asdict(EXAMPLE_CFG) | {
                                "shape_families": list(EXAMPLE_CFG.shape_families)}}
        (staging / "gt" / "scene.json").write_text(format_json(scene))
        if out_dir.exists():
            shutil.rmtree(out_dir)
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(staging, out_dir)
    return index


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "assets" / "examples" / "tabletop")
    parser.add_argument("--seed", type=int, default=SEED)
    args = parser.parse_args()
    index = make_example(args.out, args.seed)
    total = sum(p.stat().st_size for p in args.out.rglob("*") if p.is_file())
    scene = load_scene_dir_gt(args.out)
    print(f"wrote {args.out} (candidate {index}, {len(scene)} objects: {', '.join(scene)}, "
          f"{total / 1e6:.2f} MB)")
    depth = np.asarray(Image.open(args.out / "depth.png"))
    print(f"depth: {np.mean(depth > 0):.1%} valid, {depth[depth > 0].min()}-{depth.max()} mm")


def load_scene_dir_gt(example_dir: Path) -> list[str]:
    """Object kinds listed in gt/scene.json."""
    return [o["kind"] for o in json.loads((example_dir / "gt" / "scene.json").read_text())
            ["objects"]]


if __name__ == "__main__":
    main()
