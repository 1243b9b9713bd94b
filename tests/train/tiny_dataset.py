"""Writes a tiny data set in the synth format version 1 (docs/architecture.md) by ray casting
a table slab and a few boxes, so training tests do not depend on the synth generator."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from real2sim.synth.render import look_at  # the library's camera convention


def write_tiny_dataset(root: Path, n_scenes: int = 1, n_views: int = 2, width: int = 64,
                       height: int = 48, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    fx = fy = 0.9 * width
    cx, cy = (width - 1) / 2, (height - 1) / 2
    for s in range(n_scenes):
        sdir = root / f"scene_{s:05d}"
        (sdir / "meshes").mkdir(parents=True)
        objects, meshes, colors = [], [], []
        for k in range(2):
            ext = rng.uniform(0.05, 0.1, 3)
            mesh = trimesh.creation.box(extents=ext)
            pose = np.eye(4)
            pose[:3, 3] = [(-0.08 if k == 0 else 0.08) + rng.uniform(-0.02, 0.02),
                           rng.uniform(-0.03, 0.03), ext[2] / 2]
            mesh.export(sdir / "meshes" / f"object_{k:02d}.obj")
            color = [int(c) for c in rng.integers(40, 255, 3)]
            objects.append({"name": f"object_{k:02d}", "kind": "box",
                            "mesh": f"meshes/object_{k:02d}.obj",
                            "world_from_object": pose.tolist(), "symmetry": "none",
                            "color": color})
            meshes.append(mesh.copy().apply_transform(pose))
            colors.append(color)
        table = trimesh.creation.box(extents=[1.0, 1.0, 0.04])
        table.apply_translation([0, 0, -0.02])
        (sdir / "scene.json").write_text(json.dumps(
            {"objects": objects, "table": {"size": [1.0, 1.0, 0.04], "top_z": 0.0}}))
        parts = [table] + meshes
        part_colors = [[150, 120, 90]] + colors
        for v in range(n_views):
            ang = 2 * np.pi * v / n_views + 0.3
            eye = np.array([0.5 * np.cos(ang), 0.5 * np.sin(ang), 0.45])
            table_from_cam = look_at(eye, np.zeros(3))
            cols, rows = np.meshgrid(np.arange(width), np.arange(height))
            dirs_cam = np.stack([(cols - cx) / fx, (rows - cy) / fy, np.ones_like(cols, float)],
                                -1).reshape(-1, 3)
            dirs_table = dirs_cam @ table_from_cam[:3, :3].T
            depth = np.zeros(width * height)
            label = np.zeros(width * height, dtype=np.uint8)
            color = np.zeros((width * height, 3), dtype=np.uint8)
            best = np.full(width * height, np.inf)
            for pi, part in enumerate(parts):
                locs, ray_idx, _ = part.ray.intersects_location(
                    np.repeat(eye[None], len(dirs_table), 0), dirs_table, multiple_hits=False)
                dist = (locs - eye) @ table_from_cam[:3, 2]  # camera z = depth
                closer = dist < best[ray_idx]
                ri = ray_idx[closer]
                best[ri] = dist[closer]
                label[ri] = pi
                color[ri] = part_colors[pi]
            depth = np.where(np.isfinite(best), best, 0.0)
            vdir = sdir / f"view_{v:02d}"
            vdir.mkdir()
            Image.fromarray(color.reshape(height, width, 3)).save(vdir / "color.png")
            Image.fromarray(np.round(depth * 1000).astype(np.uint16).reshape(height, width)
                            ).save(vdir / "depth.png")
            Image.fromarray(label.reshape(height, width)).save(vdir / "masks.png")
            (vdir / "camera.json").write_text(json.dumps(
                {"fx": fx, "fy": fy, "cx": cx, "cy": cy, "width": width, "height": height,
                 "depth_scale": 0.001, "world_from_camera": table_from_cam.tolist()}))
    (root / "dataset.json").write_text(json.dumps(
        {"format": "real2sim-synth", "version": 2, "seed": seed, "scenes": n_scenes,
         "views": n_views, "config": {}}))
    return root


def read_view_frame(view_dir: Path):
    """The RGBDFrame (no extrinsics) of one view folder written by write_tiny_dataset."""
    from real2sim.types import CameraIntrinsics, RGBDFrame
    cam = json.loads((view_dir / "camera.json").read_text())
    depth = np.asarray(Image.open(view_dir / "depth.png")).astype(np.float32) / 1000
    return RGBDFrame(color=np.asarray(Image.open(view_dir / "color.png")), depth_m=depth,
                     intrinsics=CameraIntrinsics(cam["fx"], cam["fy"], cam["cx"], cam["cy"],
                                                 cam["width"], cam["height"]))


def tiny_frame(root: Path):
    """The one view of a one-scene 160x120 tiny data set written under root: the RGBDFrame
    the backend tests perceive."""
    data = write_tiny_dataset(root / "data", n_scenes=1, n_views=1, width=160, height=120)
    return read_view_frame(data / "scene_00000" / "view_00")
