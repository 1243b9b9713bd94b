"""The dreamup3d_completion backend (real2sim/model/completion_backend.py)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from tiny_dataset import tiny_frame

from real2sim.config import BuildConfig, ModelConfig
from real2sim.errors import ModelError
from real2sim.model.completion import CompletionNet
from real2sim.model.completion_config import tiny_completion_config
from real2sim.model.completion_backend import LEARNED, perceive_dreamup3d_completion
from real2sim.model.completion_io import remap_iso
from real2sim.model.completion_torch import load_completion_model
from real2sim.model.weights import save_weights
from real2sim.perception.geometric import perceive_geometric
from real2sim.train.completion_loop import CompletionTrainConfig, config_to_json


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("completion_backend")
    frame = tiny_frame(root)
    torch.manual_seed(0)
    cfg = CompletionTrainConfig(model=tiny_completion_config())
    ckpt = save_weights(root / "tiny.pt", CompletionNet(cfg.model), 0, config_to_json(cfg))
    return frame, BuildConfig(model=ModelConfig(completion_checkpoint=str(ckpt), device="cpu"))


def test_untrained_net_keeps_segmentation_and_the_carved_volume(setup):
    frame, cfg = setup
    geo = perceive_geometric(frame, cfg.perception)
    out = perceive_dreamup3d_completion(frame, cfg.model, cfg.perception, cfg.mesh)
    assert len(out.objects) == len(geo.objects) == 2
    assert np.array_equal(out.labels, geo.labels)
    for learned, carved in zip(out.objects, geo.objects):
        assert LEARNED in learned.flags
        assert 48 <= learned.grid.occupancy.shape[0] <= 64
        v_learned = (learned.grid.occupancy > 0.5).sum() * learned.grid.voxel_size ** 3
        v_carved = (carved.grid.occupancy > 0.5).sum() * carved.grid.voxel_size ** 3
        assert v_learned == pytest.approx(v_carved, rel=0.25)  # residual 0: the carving
        assert np.allclose(learned.box.center, carved.box.center, atol=0.01)
    assert "learned_completion" in out.timings_s


def test_iso_level_is_remapped_to_one_half():
    phi = np.array([0.0, 0.15, 0.3, 0.65, 1.0])
    assert np.allclose(remap_iso(phi, 0.3), [0.0, 0.25, 0.5, 0.75, 1.0])


def test_a_scene_checkpoint_is_refused(setup, tmp_path):
    from real2sim.model.config import tiny_model_config
    from real2sim.model.dreamup3d import DreamUp3D
    from real2sim.train.checkpoint import save_checkpoint
    from real2sim.train.config import TrainConfig
    scene_cfg = TrainConfig(model=tiny_model_config())
    path = save_checkpoint(tmp_path / "scene.pt", DreamUp3D(scene_cfg.model), None, 0, scene_cfg)
    with pytest.raises(ModelError, match="not match this version|completion"):
        load_completion_model(path)
    frame, cfg = setup
    missing = replace(cfg.model, completion_checkpoint=str(tmp_path / "none.pt"))
    with pytest.raises(ModelError, match="not found"):
        perceive_dreamup3d_completion(frame, missing, cfg.perception, cfg.mesh)


def test_voxels_the_camera_saw_through_are_emptied():
    from real2sim.model.completion_backend import empty_seen_free
    from real2sim.types import CameraIntrinsics, OccupancyGrid, OrientedBox, RGBDFrame, TablePlane
    # camera 1 m above the table looking straight down; the photo shows a surface 0.95 m away
    # (5 cm above the table) everywhere, so a full 10 cm cube on the table keeps its lower
    # half and loses the upper half the camera saw through
    intr = CameraIntrinsics(100.0, 100.0, 49.5, 49.5, 100, 100)
    frame = RGBDFrame(color=np.zeros((100, 100, 3), np.uint8),
                      depth_m=np.full((100, 100), 0.95, np.float32), intrinsics=intr)
    table_from_cam = np.diag([1.0, -1.0, -1.0, 1.0])  # camera z (down) = -table z
    table_from_cam[2, 3] = 1.0
    table = TablePlane(table_from_cam=table_from_cam, extent_table=(-1, 1, -1, 1),
                       plane_cam=np.array([0.0, 0.0, -1.0, 1.0]), inlier_count=0)
    box = OrientedBox(center=np.array([0.0, 0.0, 0.05]), rotation=np.eye(3),
                      extents=np.full(3, 0.1))
    voxel = 0.01
    grid = OccupancyGrid(np.ones((10, 10, 10), np.float32), np.full(3, -0.045), voxel)
    out = empty_seen_free(grid, box, table, frame).occupancy
    heights = grid.centers_box()[:, 2].reshape(10, 10, 10) + 0.05  # above the table
    assert np.all(out[heights < 0.04] == 1.0)  # behind the seen surface (with a voxel margin)
    assert np.all(out[heights > 0.06] == 0.0)  # in front of it
