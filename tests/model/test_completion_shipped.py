"""The shipped completion checkpoint (assets/models/dreamup3d_completion.pt) on a generated
scene: it loads, runs, and its learned shapes overlap the true boxes."""
from __future__ import annotations

import json

import numpy as np
import trimesh
from tiny_dataset import read_view_frame, write_tiny_dataset

from real2sim.config import BuildConfig
from real2sim.model.completion_backend import LEARNED, perceive_dreamup3d_completion

MIN_VOLUME_IOU = 0.5  # the carving gets 0.6-0.8 on these boxes; a broken net far less


def grid_volume_iou(obj, mesh_table: trimesh.Trimesh, n: int = 20000) -> float:
    """IoU of an ObjectEstimate's grid (> 0.5) and a table-frame mesh, by uniform samples in
    their joint bounds (nearest-voxel lookup)."""
    grid, box = obj.grid, obj.box
    centres = grid.centers_box()[grid.occupancy.reshape(-1) > 0.5] @ box.rotation.T + box.center
    lo = np.minimum(centres.min(0), mesh_table.bounds[0]) - 0.01
    hi = np.maximum(centres.max(0), mesh_table.bounds[1]) + 0.01
    pts = np.random.default_rng(0).uniform(lo, hi, (n, 3))
    idx = np.round(((pts - box.center) @ box.rotation - grid.origin_box) / grid.voxel_size)
    idx = idx.astype(int)
    ok = np.all((idx >= 0) & (idx < np.array(grid.occupancy.shape)), axis=1)
    pred = np.zeros(n, bool)
    pred[ok] = grid.occupancy[tuple(idx[ok].T)] > 0.5
    true = mesh_table.contains(pts)
    return float((pred & true).sum() / max(1, (pred | true).sum()))


def test_shipped_checkpoint_completes_a_generated_scene(tmp_path):
    data = write_tiny_dataset(tmp_path / "data", n_scenes=1, n_views=1, width=320, height=240,
                              seed=3)
    scene = json.loads((data / "scene_00000" / "scene.json").read_text())
    frame = read_view_frame(data / "scene_00000" / "view_00")
    cfg = BuildConfig()  # model.completion_checkpoint: the shipped asset
    out = perceive_dreamup3d_completion(frame, cfg.model, cfg.perception, cfg.mesh)
    assert len(out.objects) == 2
    cam = json.loads((data / "scene_00000" / "view_00" / "camera.json").read_text())
    gt_from_table = np.asarray(cam["world_from_camera"]) @ np.linalg.inv(out.table.table_from_cam)
    ious = []
    for obj in out.objects:
        assert LEARNED in obj.flags
        centre_gt = gt_from_table[:3, :3] @ obj.box.center + gt_from_table[:3, 3]
        meshes = [trimesh.load(data / "scene_00000" / o["mesh"], force="mesh")
                  .apply_transform(np.asarray(o["world_from_object"])) for o in scene["objects"]]
        mesh = min(meshes, key=lambda m: np.linalg.norm(m.centroid - centre_gt))
        ious.append(grid_volume_iou(obj, mesh.apply_transform(np.linalg.inv(gt_from_table))))
    assert min(ious) >= MIN_VOLUME_IOU, ious
