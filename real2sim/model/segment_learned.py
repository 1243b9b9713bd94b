"""The learned segmentation cue: the segmentation head (model/seghead.py) as an edge test for
the geometric segmentation graph (perception/segment.component_labels).

Per build: N points sampled (seeded) from the points above the support, one forward pass,
every point takes the embedding and foreground probability of its nearest sampled point.
A graph edge is "learned-kept" when the embeddings of its ends are closer than DELTA_PUSH
(half-way between the pull margin and the distance between two objects' means) and both
ends are foreground (probability >= FG_THRESHOLD).
Modes: "learned": an edge is kept when it is learned-kept and its 3D length is below
cluster_distance_m (no colour or crease cut); "fused": an edge is kept when it is
learned-kept and geometrically continuous (not cut by distance; a colour-only cut is
overruled by the head, which has seen textured objects and touching objects of one colour);
concave creases cut as in the geometric mode.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from real2sim.errors import ConfigError
from real2sim.model.seghead import (DELTA_PUSH, SegmentationHead, seghead_config_from_json)
from real2sim.model.weights import parse_checkpoint_config, read_checkpoint

MODES = ("learned", "fused")
FG_THRESHOLD = 0.5


@lru_cache(maxsize=2)
def load_segmentation_head(path: str) -> SegmentationHead:
    """The head of a `real2sim train-segmentation` checkpoint, in eval mode on the CPU."""
    data = read_checkpoint(path)
    cfg = parse_checkpoint_config(data, path, seghead_config_from_json)
    model = SegmentationHead(cfg)
    model.load_state_dict(data["state_dict"])
    return model.eval()


def predict_points(model: SegmentationHead, points_table: np.ndarray, colors: np.ndarray,
                   normals_table: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(embedding (N, E) float32, foreground probability (N,)) for every one of the (N, 3)
    points (table frame, metres; colours (N, 3) in [0, 1]; unit normals (N, 3))."""
    n = model.cfg.num_points
    rng = np.random.default_rng(seed)
    pick = rng.permutation(len(points_table))[:n] if len(points_table) >= n else \
        rng.choice(len(points_table), n)
    with torch.no_grad():
        emb, fg = model(*(torch.as_tensor(a[pick], dtype=torch.float32)[None]
                          for a in (points_table, colors, normals_table)))
    nearest = cKDTree(points_table[pick]).query(points_table, k=1)[1]
    return emb[0].numpy()[nearest], torch.sigmoid(fg[0]).numpy()[nearest]


class LearnedEdgeCue:
    """callable(points, colors, normals, edges, geometric_keep, cfg) -> (keep (E,) bool,
    use_creases) for perception.segment.component_labels."""

    def __init__(self, checkpoint: str | Path, mode: str, seed: int = 0):
        if mode not in MODES:
            raise ConfigError(f"perception.segmentation: unknown mode '{mode}'; valid: "
                              f"geometric, {', '.join(MODES)}")
        self.model = load_segmentation_head(str(checkpoint))
        self.mode, self.seed = mode, seed

    def __call__(self, points: np.ndarray, colors: np.ndarray, normals: np.ndarray,
                 edges: np.ndarray, geometric_keep: np.ndarray, colour_only: np.ndarray,
                 cluster_distance_m: float) -> tuple[np.ndarray, bool]:
        emb, fg = predict_points(self.model, points, colors, normals, self.seed)
        i, j = edges[:, 0], edges[:, 1]
        learned = (np.linalg.norm(emb[i] - emb[j], axis=1) < DELTA_PUSH) & \
            (fg[i] >= FG_THRESHOLD) & (fg[j] >= FG_THRESHOLD)
        if self.mode == "fused":  # geometry where it is sure, the head instead of colour
            return (geometric_keep | colour_only) & learned, True
        near = np.linalg.norm(points[i] - points[j], axis=1) < cluster_distance_m
        return learned & near, False
