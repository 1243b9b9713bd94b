"""Deterministic writers of the synthetic data set files (docs/data_format.md)."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
from PIL import Image

_NUMBER_LIST = re.compile(r"\[\s*(-?[0-9][-0-9.eE+]*(?:,\s*-?[0-9][-0-9.eE+]*)*)\s*\]")


def write_view(view_dir: Path, color: np.ndarray, depth_m: np.ndarray, masks: np.ndarray,
               intrinsics, table_from_cam: np.ndarray, compress_level: int,
               n_objects: int, extra: dict | None = None) -> None:
    """Write color.png (RGB), depth.png (uint16 mm), masks.png (uint8) and camera.json
    (with the keys of `extra` added: sensor, roll_rad, elevation_rad, ...)."""
    view_dir.mkdir(parents=True, exist_ok=True)
    depth_mm = np.clip(np.round(depth_m * 1000.0), 0, 65535).astype(np.uint16)
    Image.fromarray(color, mode="RGB").save(view_dir / "color.png", compress_level=compress_level)
    Image.fromarray(depth_mm).save(view_dir / "depth.png", compress_level=compress_level)
    Image.fromarray(masks.astype(np.uint8), mode="L").save(view_dir / "masks.png",
                                                           compress_level=compress_level)
    visible = np.bincount(masks.ravel(), minlength=n_objects + 1)[1:n_objects + 1]
    write_json(view_dir / "camera.json", {
        "fx": round(float(intrinsics.fx), 6), "fy": round(float(intrinsics.fy), 6),
        "cx": round(float(intrinsics.cx), 6), "cy": round(float(intrinsics.cy), 6),
        "width": int(intrinsics.width), "height": int(intrinsics.height), "depth_scale": 0.001,
        "world_from_camera": round_matrix(table_from_cam),
        "visible_pixels": [int(n) for n in visible], **(extra or {})})


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Plain OBJ, 6 decimals (1 um), 1-based faces; fixed format so bytes are reproducible."""
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in np.asarray(vertices)]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces)]
    path.write_text("\n".join(lines) + "\n")


def round_matrix(matrix: np.ndarray) -> list[list[float]]:
    # 1e-9 keeps metres/rotations exact enough and the text stable; +0.0 folds -0.0
    return [[round(float(v), 9) + 0.0 for v in row] for row in np.asarray(matrix)]


def write_json(path: Path, data: dict) -> None:
    path.write_text(format_json(data))


def format_json(data: dict) -> str:
    """Sorted-key JSON, indented, with lists of plain numbers on one line (matrix rows)."""
    text = json.dumps(data, indent=1, sort_keys=True)
    return _NUMBER_LIST.sub(lambda m: "[" + ", ".join(
        v.strip() for v in m.group(1).split(",")) + "]", text) + "\n"
