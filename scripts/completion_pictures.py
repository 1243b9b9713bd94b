"""Pictures of held-out objects: input view, carved, learned, truth (issue 12, docs/results.md).

    .venv/bin/python scripts/completion_pictures.py DATA CHECKPOINT OUT.png [--objects 5]

For the first objects of DATA's held-out-split scenes (view 0) that the geometric segmentation
finds: the colour crop of the object's pixels, then the same oblique depth-shaded render of
its carved grid (perception/completion.py), of the learned completion
(model/completion_backend.py) and of the true mesh voxelised on the learned grid.
"""
from __future__ import annotations

import argparse
import copy

import numpy as np
import open3d as o3d
import torch
from PIL import Image, ImageDraw

from real2sim.config import BuildConfig
from real2sim.eval.runner import frame_from_view
from real2sim.model.completion_backend import complete_objects
from real2sim.model.completion_torch import TorchRunner, load_completion_model
from real2sim.perception.geometric import perceive_geometric
from real2sim.synth.dataset import load_dataset

PANEL = 128  # pixels per panel edge


def render_points(points: np.ndarray, centre: np.ndarray, half: float, voxel: float
                  ) -> Image.Image:
    """Oblique orthographic z-buffer render (azimuth 35, elevation 30 deg) of (M, 3)
    table-frame voxel centres of edge `voxel` metres, shaded by depth; grey background."""
    az, el = np.deg2rad(35.0), np.deg2rad(30.0)
    right = np.array([np.cos(az), -np.sin(az), 0.0])
    toward = np.array([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)])
    up = np.cross(toward, right)
    rel = points - centre
    u = ((rel @ right) / half * 0.45 + 0.5) * PANEL
    v = (0.5 - (rel @ up) / half * 0.45) * PANEL
    depth = rel @ toward
    image = np.full((PANEL, PANEL), 235.0)
    zbuf = np.full((PANEL, PANEL), -np.inf)
    splat = range(int(np.ceil(voxel / half * 0.45 * PANEL)) + 1)
    for du in splat:
        for dv in splat:
            cols = np.clip(u.astype(int) + du, 0, PANEL - 1)
            rows = np.clip(v.astype(int) + dv, 0, PANEL - 1)
            order = np.argsort(depth)
            zbuf[rows[order], cols[order]] = depth[order]  # later (nearer) points win
    seen = np.isfinite(zbuf)
    if seen.any():
        z = zbuf[seen]
        image[seen] = 60 + 150 * (z - z.min()) / max(float(np.ptp(z)), 1e-6)
    return Image.fromarray(image.astype(np.uint8)).convert("RGB")


def occupied_table(obj) -> np.ndarray:
    """(M, 3) table-frame centres of an ObjectEstimate's voxels above 0.5."""
    keep = obj.grid.occupancy.reshape(-1) > 0.5
    return obj.grid.centers_box()[keep] @ obj.box.rotation.T + obj.box.center


def truth_points(mesh_table, learned) -> np.ndarray:
    """Centres of the learned grid's voxels that lie inside the true (table-frame) mesh."""
    centres = learned.grid.centers_box() @ learned.box.rotation.T + learned.box.center
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh_table.vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(mesh_table.faces, np.uint32)))
    inside = scene.compute_occupancy(o3d.core.Tensor(centres.astype(np.float32))).numpy()
    return centres[inside > 0.5]


def crop(view, pixel_indices: np.ndarray) -> Image.Image:
    h, w = view.depth_m.shape
    rows, cols = np.divmod(pixel_indices, w)
    pad = 8
    box = (max(cols.min() - pad, 0), max(rows.min() - pad, 0), min(cols.max() + pad, w),
           min(rows.max() + pad, h))
    return Image.fromarray(view.color).crop(box).resize((PANEL, PANEL))


def object_rows(data: str, checkpoint: str, n_objects: int) -> list[list[Image.Image]]:
    dataset = load_dataset(data)
    cfg = BuildConfig()
    model = load_completion_model(checkpoint)
    rows = []
    for i in range(len(dataset)):
        scene = dataset.load_scene(i)
        if scene.split != "heldout":
            continue
        view = scene.views[0]
        geo = perceive_geometric(frame_from_view(view), cfg.perception)
        learned = copy.deepcopy(geo.objects)
        complete_objects(learned, TorchRunner(model, torch.device("cpu")), cfg.perception,
                         cfg.mesh)
        gt_from_table = view.world_from_cam @ np.linalg.inv(geo.table.table_from_cam)
        table_from_gt = np.linalg.inv(gt_from_table)
        masks = view.masks.reshape(-1)
        for carved, mine in zip(geo.objects, learned):
            labels = masks[carved.pixel_indices]
            k = int(np.bincount(labels).argmax()) - 1
            if k < 0 or scene.objects[k].split != "heldout":
                continue
            mesh = scene.objects[k].mesh_world().apply_transform(table_from_gt)
            half = 0.6 * float(mine.box.extents.max()) + 0.01
            centre = mine.box.center
            panels = [crop(view, carved.pixel_indices)]
            for points, voxel in ((occupied_table(carved), carved.grid.voxel_size),
                                  (occupied_table(mine), mine.grid.voxel_size),
                                  (truth_points(mesh, mine), mine.grid.voxel_size)):
                panels.append(render_points(points, centre, half, voxel))
            rows.append(panels)
            if len(rows) == n_objects:
                return rows
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("checkpoint")
    parser.add_argument("out")
    parser.add_argument("--objects", type=int, default=5)
    args = parser.parse_args()
    rows = object_rows(args.data, args.checkpoint, args.objects)
    titles = ("input view", "carved", "learned", "truth")
    sheet = Image.new("RGB", (PANEL * 4, 16 + PANEL * len(rows)), "white")
    draw = ImageDraw.Draw(sheet)
    for j, title in enumerate(titles):
        draw.text((j * PANEL + 4, 2), title, fill="black")
    for r, row in enumerate(rows):
        for j, panel in enumerate(row):
            sheet.paste(panel, (j * PANEL, 16 + r * PANEL))
    sheet.save(args.out, optimize=True)


if __name__ == "__main__":
    main()
