"""Learned instance segmentation head: the KPConv U-Net of model/backbone.py with an
embedding head and a foreground head, trained on synth masks (train/segmentation.py).

Input per point: RGB in [0, 1], height above the support (metres), the unit normal in the
table frame and a constant 1 (8 channels). Output: an embedding (B, N, E) in which points of
one object lie within DELTA_PULL of their object's mean and different objects' means lie at
least 2 x DELTA_PUSH apart (the discriminative loss of De Brabandere et al. 2017, as in
Unseen Object Clustering), and a foreground logit (B, N) (object versus background: bin
walls, distractors, grippers, table ripple). Letters: B batch, N points, E embedding size.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

import torch
from torch import nn

from real2sim.config import config_from_dict
from real2sim.model.backbone import KPUNet, make_mlp

SEG_INPUT_CHANNELS = 8  # RGB, height, normal xyz, 1
DELTA_PULL = 0.25  # embedding distance within which a point counts as on its object's mean
DELTA_PUSH = 1.0  # half the smallest distance between two objects' means


@dataclass(frozen=True)
class SegHeadConfig:
    """Architecture of the segmentation head (stored in its checkpoint as JSON). Field names
    match DreamUp3DConfig's backbone fields, so KPUNet reads either."""

    num_points: int = 2048  # N points per forward (sampled from the points above the support)
    embedding_dim: int = 8  # E
    backbone_channels: tuple[int, ...] = (32, 64, 128)  # U-Net width per level
    backbone_radii_m: tuple[float, ...] = (0.02, 0.045, 0.09)  # KPConv radius per level
    neighbours: int = 16  # M neighbours per KPConv query
    kernel_points: int = 15  # K kernel points
    pool_stride: int = 4  # points kept per level = previous / stride


def tiny_seghead_config(**overrides) -> SegHeadConfig:
    """Tiny sizes (N=64) for unit tests: well under a second per step on one core."""
    values = dict(num_points=64, embedding_dim=4, backbone_channels=(8, 16),
                  backbone_radii_m=(0.05, 0.1), neighbours=8, kernel_points=5)
    values.update(overrides)
    return SegHeadConfig(**values)


def seghead_config_to_json(cfg: SegHeadConfig) -> str:
    return json.dumps(dataclasses.asdict(cfg), sort_keys=True)


def seghead_config_from_json(text: str) -> SegHeadConfig:
    return config_from_dict(SegHeadConfig, json.loads(text).get("model", {}),
                            where="segmentation checkpoint config.model")


class SegmentationHead(nn.Module):
    """KPUNet -> (embedding (B, N, E), foreground logit (B, N))."""

    def __init__(self, cfg: SegHeadConfig):
        super().__init__()
        self.cfg = cfg
        self.unet = KPUNet(cfg, in_channels=SEG_INPUT_CHANNELS)
        c = self.unet.out_channels
        self.embed_head = make_mlp([c, c, cfg.embedding_dim])
        self.fg_head = make_mlp([c, c, 1])

    def forward(self, points_table: torch.Tensor, colors: torch.Tensor,
                normals_table: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """points_table (B, N, 3) metres, table frame (support z = 0); colors (B, N, 3) in
        [0, 1]; normals_table (B, N, 3) unit -> embedding (B, N, E), fg_logit (B, N)."""
        ones = torch.ones_like(points_table[..., :1])
        # (B, N, 8): RGB, height, normal, 1
        feats = torch.cat([colors, points_table[..., 2:3], normals_table, ones], dim=-1)
        zeta = self.unet(points_table, feats)  # (B, N, C)
        return self.embed_head(zeta), self.fg_head(zeta).squeeze(-1)


def discriminative_loss(embedding: torch.Tensor, labels: torch.Tensor
                        ) -> tuple[torch.Tensor, torch.Tensor]:
    """Pull and push terms of one sample. embedding (N, E); labels (N,) int64, 0 background
    (ignored), k > 0 object k. Returns (pull, push) scalars (0 when undefined)."""
    fg = labels > 0
    if not fg.any():
        zero = embedding.sum() * 0.0
        return zero, zero
    emb, lab = embedding[fg], labels[fg]
    ids, inverse = torch.unique(lab, return_inverse=True)
    counts = torch.bincount(inverse, minlength=len(ids)).float()
    means = torch.zeros(len(ids), emb.shape[1], dtype=emb.dtype).index_add_(0, inverse, emb)
    means = means / counts[:, None]  # (S, E) one mean per object
    dist = (emb - means[inverse]).norm(dim=1)
    pull_point = torch.relu(dist - DELTA_PULL) ** 2
    pull = (torch.zeros(len(ids), dtype=emb.dtype).index_add_(0, inverse, pull_point)
            / counts).mean()
    if len(ids) < 2:
        return pull, emb.sum() * 0.0
    pair = torch.cdist(means, means)  # (S, S)
    off = ~torch.eye(len(ids), dtype=torch.bool)
    push = (torch.relu(2 * DELTA_PUSH - pair[off]) ** 2).mean()
    return pull, push
