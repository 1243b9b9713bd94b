"""The bundled example is complete, small, and consistent with its ground truth."""
import json
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

EXAMPLE = Path(__file__).resolve().parents[2] / "assets" / "examples" / "tabletop"


def test_example_files_and_size():
    for name in ("color.png", "depth.png", "camera.json", "gt/scene.json", "gt/masks.png"):
        assert (EXAMPLE / name).is_file(), name
    total = sum(p.stat().st_size for p in EXAMPLE.rglob("*") if p.is_file())
    assert total < 1_000_000


def test_example_consistent():
    cam = json.loads((EXAMPLE / "camera.json").read_text())
    for key in ("fx", "fy", "cx", "cy", "width", "height", "depth_scale", "world_from_camera"):
        assert key in cam
    depth = np.asarray(Image.open(EXAMPLE / "depth.png"))
    color = np.asarray(Image.open(EXAMPLE / "color.png"))
    masks = np.asarray(Image.open(EXAMPLE / "gt" / "masks.png"))
    assert depth.dtype == np.uint16 and depth.shape == (cam["height"], cam["width"])
    assert color.shape == (cam["height"], cam["width"], 3)
    scene = json.loads((EXAMPLE / "gt" / "scene.json").read_text())
    assert 4 <= len(scene["objects"]) <= 5
    assert set(np.unique(masks)) == set(range(len(scene["objects"]) + 1))
    border = np.concatenate([masks[0], masks[-1], masks[:, 0], masks[:, -1]])
    assert not border.any()  # no object touches the image border
    assert 0.9 < np.mean(depth > 0) < 1.0  # realistic noise: some holes, mostly valid
    for obj in scene["objects"]:
        mesh = trimesh.load(EXAMPLE / "gt" / obj["mesh"], force="mesh")
        assert mesh.is_watertight
