"""Writers of tiny synthetic inputs for the io tests."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image


def write_color(path: Path, height: int = 48, width: int = 64) -> np.ndarray:
    """A deterministic (H, W, 3) uint8 gradient saved as PNG/JPEG by suffix."""
    ys, xs = np.mgrid[0:height, 0:width]
    color = np.stack([xs * 4 % 256, ys * 5 % 256, (xs + ys) % 256], axis=2).astype(np.uint8)
    Image.fromarray(color).save(path)
    return color


def write_depth_png(path: Path, depth_mm: np.ndarray) -> None:
    """(H, W) integer millimetres as a 16-bit single-channel PNG."""
    Image.fromarray(np.asarray(depth_mm, dtype=np.uint16)).save(path)


def plane_depth_mm(height: int = 48, width: int = 64) -> np.ndarray:
    """(H, W) uint16 depth of a tilted plane, 600-800 mm."""
    ys, xs = np.mgrid[0:height, 0:width]
    return (600 + 200 * ys / max(height - 1, 1) + 0 * xs).astype(np.uint16)


def write_camera(path: Path, width: int = 64, height: int = 48, **extra) -> dict:
    """A camera.json with a 60-degree-ish horizontal field of view."""
    data = {"fx": 55.0, "fy": 55.0, "cx": (width - 1) / 2, "cy": (height - 1) / 2,
            "width": width, "height": height, **extra}
    path.write_text(json.dumps(data))
    return data


class Samples:
    """The writers above, handed to tests as the `samples` fixture (conftest modules are not
    importable by name under every pytest import mode)."""

    write_color = staticmethod(write_color)
    write_depth_png = staticmethod(write_depth_png)
    plane_depth_mm = staticmethod(plane_depth_mm)
    write_camera = staticmethod(write_camera)


@pytest.fixture
def samples() -> type[Samples]:
    return Samples


@pytest.fixture
def capture(tmp_path: Path) -> Path:
    """A folder with color.png, depth.png (mm) and camera.json for a 64x48 frame."""
    write_color(tmp_path / "color.png")
    write_depth_png(tmp_path / "depth.png", plane_depth_mm())
    write_camera(tmp_path / "camera.json")
    return tmp_path
