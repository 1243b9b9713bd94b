"""KPConv encoders of canonicalised point sets: shape (e_k), object (Gaussian z_k) and
background (z_bg). Input features are the masked scene features zeta_feat * m_k plus the mask.
Letters: B sets (batch x slots), N points per set, C channels, L latent size.
"""
from __future__ import annotations

import torch
from torch import nn

from real2sim.model.backbone import make_mlp
from real2sim.model.config import DreamUp3DConfig
from real2sim.model.kpconv import KPBlock


class PointSetEncoder(nn.Module):
    """KPConv blocks (strided after the first) + mask-weighted mean/max pooling -> (B, out)."""

    def __init__(self, cfg: DreamUp3DConfig, in_channels: int, out_dim: int):
        super().__init__()
        chans, radii = cfg.encoder_channels, cfg.encoder_radii
        blocks, prev = [], in_channels
        for i, (c, r) in enumerate(zip(chans, radii)):
            blocks.append(KPBlock(prev, c, r, cfg.kernel_points, cfg.neighbours,
                                  stride=1 if i == 0 else cfg.pool_stride))
            prev = c
        self.blocks = nn.ModuleList(blocks)
        self.head = make_mlp([2 * prev, 2 * prev, out_dim])

    def forward(self, points: torch.Tensor, features: torch.Tensor,
                weights: torch.Tensor) -> torch.Tensor:
        """points (B, N, 3), features (B, N, C), weights (B, N) soft mask -> (B, out_dim)."""
        pts, feat = points, features
        w = weights
        for block in self.blocks:
            stride = block.stride
            pts, feat = block(pts, feat)
            if stride > 1:
                w = w[:, ::stride]
        wn = w.unsqueeze(-1)
        mean = (feat * wn).sum(1) / wn.sum(1).clamp(min=1e-3)
        peak = (feat * wn).max(dim=1).values
        return self.head(torch.cat([mean, peak], dim=-1))


class GaussianEncoder(nn.Module):
    """PointSetEncoder whose output is split into (mu, logvar) of a diagonal Gaussian."""

    def __init__(self, cfg: DreamUp3DConfig, in_channels: int):
        super().__init__()
        self.encoder = PointSetEncoder(cfg, in_channels, 2 * cfg.latent_dim)

    def forward(self, points: torch.Tensor, features: torch.Tensor, weights: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """points (B, N, 3), features (B, N, C), weights (B, N) -> mu, logvar (B, L)."""
        mu, logvar = self.encoder(points, features, weights).chunk(2, dim=-1)
        return mu, logvar.clamp(-8.0, 4.0)


def encoder_in_channels(cfg: DreamUp3DConfig) -> int:
    """zeta_feat * m (C) + the mask itself (1) + canonical height (1)."""
    return cfg.feature_dim + 2
