"""U-Net of KPConv blocks over the scene points with two MLP heads (zeta_seg, zeta_feat)."""
from __future__ import annotations

import torch
from torch import nn

from real2sim.model.config import DreamUp3DConfig
from real2sim.model.kpconv import KPBlock, upsample_nearest

# RGB in [0, 1] plus the height above the table (metres) and a constant 1 (lets the first
# layer see point density even on a uniformly coloured surface).
INPUT_CHANNELS = 5


def make_mlp(sizes: list[int], final_act: bool = False) -> nn.Sequential:
    """Linear layers with LeakyReLU between them (and after the last if final_act)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or final_act:
            layers.append(nn.LeakyReLU(0.1))
    return nn.Sequential(*layers)


class KPUNet(nn.Module):
    """Encoder levels N -> N/stride -> ... with skip connections and nearest upsampling."""

    def __init__(self, cfg: DreamUp3DConfig, in_channels: int = INPUT_CHANNELS):
        super().__init__()
        chans, radii = cfg.backbone_channels, cfg.backbone_radii_m
        kp, nb = cfg.kernel_points, cfg.neighbours
        self.stem = KPBlock(in_channels, chans[0], radii[0], kp, nb)
        self.down = nn.ModuleList(
            KPBlock(chans[i - 1], chans[i], radii[i], kp, nb, stride=cfg.pool_stride)
            for i in range(1, len(chans)))
        self.up = nn.ModuleList(
            make_mlp([chans[i] + chans[i - 1], chans[i - 1]], final_act=True)
            for i in range(len(chans) - 1, 0, -1))
        self.out_channels = chans[0]

    def forward(self, points: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        """points (B, N, 3) table-frame metres, features (B, N, C_in) -> (B, N, chans[0])."""
        pts, feat = self.stem(points, features)
        skips = [(pts, feat)]
        for block in self.down:
            pts, feat = block(pts, feat)
            skips.append((pts, feat))
        for i, mlp in enumerate(self.up):
            fine_pts, fine_feat = skips[-2 - i]
            up = upsample_nearest(fine_pts, pts, feat)
            feat = mlp(torch.cat([up, fine_feat], dim=-1))
            pts = fine_pts
        return feat


class Backbone(nn.Module):
    """KPConv U-Net plus the GENESIS-v2 style heads.

    Returns zeta_seg (B, N, C) for IC-SBP and zeta_feat (B, N, C) for the encoders
    (C = cfg.feature_dim).
    """

    def __init__(self, cfg: DreamUp3DConfig):
        super().__init__()
        self.unet = KPUNet(cfg)
        c, d = self.unet.out_channels, cfg.feature_dim
        self.seg_head = make_mlp([c, c, d])
        self.feat_head = make_mlp([c, c, d])

    def forward(self, points_table: torch.Tensor, colors: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """points_table (B, N, 3) metres (table z = 0), colors (B, N, 3) in [0, 1]
        -> zeta_seg, zeta_feat (B, N, C)."""
        ones = torch.ones_like(points_table[..., :1])
        feats = torch.cat([colors, points_table[..., 2:3], ones], dim=-1)  # (B, N, 5)
        zeta = self.unet(points_table, feats)
        return self.seg_head(zeta), self.feat_head(zeta)
