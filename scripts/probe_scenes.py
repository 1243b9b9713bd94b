"""The loop the dev probes share (scripts/shell_probe.py, scripts/wall_probe.py): each scene of
a synth data set through the default backend's perception."""
from __future__ import annotations

import numpy as np

from real2sim.backends import perceive_dreamup3d_completion
from real2sim.config import BuildConfig
from real2sim.synth.dataset import load_dataset
from real2sim.types import RGBDFrame


def learned_scenes(data: str, lo: int, hi: int, cfg: BuildConfig):
    """Yields (index, scene, its first view, PerceptionResult, table_from_world (4, 4)) of the
    scenes lo..hi-1 of the data set at data."""
    dataset = load_dataset(data)
    for index in range(lo, min(hi, len(dataset))):
        scene = dataset.load_scene(index)
        view = scene.views[0]
        frame = RGBDFrame(color=view.color, depth_m=view.depth_m, intrinsics=view.intrinsics)
        result = perceive_dreamup3d_completion(frame, cfg)
        table_from_world = result.table.table_from_cam @ np.linalg.inv(view.world_from_cam)
        yield index, scene, view, result, table_from_world
