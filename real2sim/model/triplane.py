"""Tri-plane generative radiance field decoder (EG3D-style) used by all three GRAFs.

A latent (B, L) becomes three axis-aligned feature planes (B, 3, C, R, R): plane 0 spans
(x, y), plane 1 (x, z), plane 2 (y, z). A query p = (x, y, z) in [-1, 1]^3 reads plane 0 at
(x, y), plane 1 at (x, z), plane 2 at (y, z). grid_sample takes grid[..., 0] along the plane's
width (last axis) and grid[..., 1] along its height, so the first coordinate of each pair is
the width coordinate. The summed features go through a small MLP to sigma (occupancy logit)
and optionally an RGB colour (the paper's c_k(p, d); we drop the view direction since the
synthetic and tabletop surfaces are close to Lambertian).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from real2sim.model.backbone import make_mlp

# (width coordinate, height coordinate) of each plane: xy, xz, yz.
PLANE_AXES = ((0, 1), (0, 2), (1, 2))


def sample_triplane(planes: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Bilinear features of each plane at the points.

    planes: (B, 3, C, R, R); points: (B, N, 3) in [-1, 1] (zero features outside).
    Returns (B, 3, N, C).
    """
    b, _, c, r, _ = planes.shape
    out = []
    for i, (u, v) in enumerate(PLANE_AXES):
        grid = torch.stack([points[..., u], points[..., v]], dim=-1).unsqueeze(1)  # (B, 1, N, 2)
        feat = F.grid_sample(planes[:, i], grid, mode="bilinear", padding_mode="zeros",
                             align_corners=False)  # (B, C, 1, N)
        out.append(feat[:, :, 0].transpose(1, 2))
    return torch.stack(out, dim=1)


class TriplaneGenerator(nn.Module):
    """latent (B, L) -> planes (B, 3, C, R, R) via a linear map to a coarse grid and
    upsample+conv stages (bilinear x2 each) up to R."""

    def __init__(self, latent_dim: int, channels: int, resolution: int):
        super().__init__()
        self.channels, self.resolution = channels, resolution
        base = max(2, resolution // 4)
        self.base = base
        width = 3 * channels
        self.fc = nn.Linear(latent_dim, width * base * base)
        stages = []
        size = base
        while size < resolution:
            stages.append(nn.Conv2d(width, width, 3, padding=1))
            size *= 2
        self.stages = nn.ModuleList(stages)
        self.out = nn.Conv2d(width, width, 3, padding=1)

    def forward(self, latent: torch.Tensor) -> torch.Tensor:
        """latent (B, L) -> planes (B, 3, C, R, R)."""
        b = latent.shape[0]
        x = self.fc(latent).view(b, 3 * self.channels, self.base, self.base)  # (B, 3C, base, base)
        for conv in self.stages:
            x = F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=False)
            x = F.leaky_relu(conv(x), 0.1)
        if x.shape[-1] != self.resolution:
            x = F.interpolate(x, size=(self.resolution, self.resolution), mode="bilinear",
                              align_corners=False)
        x = self.out(x)
        return x.view(b, 3, self.channels, self.resolution, self.resolution)


class TriplaneGRAF(nn.Module):
    """A GRAF: latent + query points -> sigma (B, N) [and colour (B, N, 3) in [0, 1]].

    Queries outside the unit cube get sigma = OUTSIDE_SIGMA: an object or the background is
    empty outside its own box.
    """

    OUTSIDE_SIGMA = -12.0

    def __init__(self, latent_dim: int, channels: int, resolution: int, hidden: int,
                 with_colour: bool):
        super().__init__()
        self.with_colour = with_colour
        self.generator = TriplaneGenerator(latent_dim, channels, resolution)
        self.mlp = make_mlp([channels, hidden, hidden, 4 if with_colour else 1])

    def make_planes(self, latent: torch.Tensor) -> torch.Tensor:
        """latent (B, L) -> planes (B, 3, C, R, R)."""
        return self.generator(latent)

    def query(self, planes: torch.Tensor, points: torch.Tensor
              ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """planes (B, 3, C, R, R), points (B, N, 3) canonical -> sigma (B, N), colour (B, N, 3)."""
        feat = sample_triplane(planes, points).sum(dim=1)  # (B, N, C)
        out = self.mlp(feat)
        inside = (points.abs() <= 1.0).all(dim=-1)
        sigma = torch.where(inside, out[..., 0], torch.full_like(out[..., 0],
                                                                 self.OUTSIDE_SIGMA))
        colour = torch.sigmoid(out[..., 1:4]) if self.with_colour else None
        return sigma, colour

    def forward(self, latent: torch.Tensor, points: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """latent (B, L), points (B, N, 3) canonical -> sigma (B, N), colour (B, N, 3) or None."""
        return self.query(self.make_planes(latent), points)


def occupancy_from_sigma(sigma: torch.Tensor) -> torch.Tensor:
    """phi = tanh(softplus(sigma)) in [0, 1) (paper eq. 3)."""
    return torch.tanh(F.softplus(sigma))
