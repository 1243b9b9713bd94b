"""Rigid KPConv (Thomas et al. 2019) in plain PyTorch.

Neighbours come from torch.cdist + topk (a fixed M per query) and are masked by a radius, so
tensors stay dense. Only relative coordinates enter the kernel, which makes every layer
invariant to translating the input. Letters: B batch, N input points, Q query points,
M neighbours, K kernel points, C channels.
"""
from __future__ import annotations

import math

import torch
from torch import nn


def make_kernel_points(num_points: int, radius: float) -> torch.Tensor:
    """(K, 3) deterministic kernel: the centre plus K-1 points on a Fibonacci sphere.

    A fixed arrangement (no random optimisation as in the original KPConv) keeps checkpoints
    reproducible; the sphere sits at 2/3 of the radius so kernels overlap the neighbourhood.
    """
    if num_points < 2:
        return torch.zeros(1, 3)
    n = num_points - 1
    i = torch.arange(n, dtype=torch.float64) + 0.5
    polar = torch.acos(1.0 - 2.0 * i / n)
    azimuth = math.pi * (1.0 + 5.0 ** 0.5) * i
    sphere = torch.stack([torch.cos(azimuth) * torch.sin(polar),
                          torch.sin(azimuth) * torch.sin(polar), torch.cos(polar)], dim=-1)
    pts = torch.cat([torch.zeros(1, 3, dtype=torch.float64), sphere * (2.0 / 3.0) * radius])
    return pts.float()


def find_neighbours(query: torch.Tensor, support: torch.Tensor, num: int,
                    radius: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Indices (B, Q, M) of the M nearest support points of each query and a (B, Q, M) bool
    mask of those within `radius`. query: (B, Q, 3), support: (B, N, 3)."""
    num = min(num, support.shape[1])
    dist = torch.cdist(query, support)  # (B, Q, N)
    d, idx = dist.topk(num, dim=-1, largest=False)
    return idx, d <= radius


def gather_points(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """values (B, N, C) gathered at idx (B, Q, M) -> (B, Q, M, C)."""
    b, q, m = idx.shape
    flat = idx.reshape(b, q * m, 1).expand(-1, -1, values.shape[-1])
    return values.gather(1, flat).reshape(b, q, m, values.shape[-1])


class KPConv(nn.Module):
    """One rigid KPConv: out(q) = sum_m sum_k h(p_m - q, x_k) W_k f_m / #valid neighbours,
    h = max(0, 1 - |p_m - q - x_k| / sigma) (linear correlation)."""

    def __init__(self, in_channels: int, out_channels: int, radius: float,
                 num_kernel_points: int = 15, num_neighbours: int = 16,
                 sigma_ratio: float = 0.5):
        super().__init__()
        self.radius = float(radius)
        self.sigma = float(radius) * sigma_ratio
        self.num_neighbours = num_neighbours
        self.register_buffer("kernel_points", make_kernel_points(num_kernel_points, radius))
        k = self.kernel_points.shape[0]
        self.weight = nn.Parameter(torch.randn(k * in_channels, out_channels)
                                   * (2.0 / (k * in_channels)) ** 0.5)
        self.bias = nn.Parameter(torch.zeros(out_channels))

    def forward(self, query: torch.Tensor, support: torch.Tensor,
                features: torch.Tensor) -> torch.Tensor:
        """query (B, Q, 3), support (B, N, 3), features (B, N, C_in) -> (B, Q, C_out)."""
        idx, valid = find_neighbours(query, support, self.num_neighbours, self.radius)
        rel = gather_points(support, idx) - query.unsqueeze(2)  # (B, Q, M, 3)
        nb_feat = gather_points(features, idx) * valid.unsqueeze(-1)  # (B, Q, M, C)
        # |rel - x_k|^2 expanded, so no (B, Q, M, K, 3) tensor is ever built
        kp = self.kernel_points
        sq = ((rel * rel).sum(-1, keepdim=True) - 2.0 * rel @ kp.T
              + (kp * kp).sum(-1))  # (B, Q, M, K)
        corr = torch.clamp(1.0 - sq.clamp(min=1e-12).sqrt() / self.sigma, min=0.0)
        weighted = torch.einsum("bqmk,bqmc->bqkc", corr, nb_feat)  # (B, Q, K, C)
        count = valid.sum(-1, keepdim=True).clamp(min=1).to(weighted.dtype)  # (B, Q, 1)
        out = weighted.flatten(2) @ self.weight / count
        return out + self.bias


class KPBlock(nn.Module):
    """KPConv + GroupNorm + LeakyReLU, optionally strided (queries = every stride-th point).

    Strided pooling keeps every stride-th point: inputs are randomly ordered (the down-sampling
    shuffles them), so this is a uniform random subset without the cost of farthest-point
    sampling.
    """

    def __init__(self, in_channels: int, out_channels: int, radius: float,
                 num_kernel_points: int, num_neighbours: int, stride: int = 1):
        super().__init__()
        self.stride = stride
        self.conv = KPConv(in_channels, out_channels, radius, num_kernel_points, num_neighbours)
        self.norm = nn.GroupNorm(min(8, out_channels), out_channels)
        self.act = nn.LeakyReLU(0.1)

    def forward(self, points: torch.Tensor, features: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """points (B, N, 3), features (B, N, C) -> (query points (B, N/stride, 3), (B, ., C'))."""
        query = points[:, ::self.stride] if self.stride > 1 else points
        out = self.conv(query, points, features)
        out = self.norm(out.transpose(1, 2)).transpose(1, 2)
        return query, self.act(out)


def upsample_nearest(fine: torch.Tensor, coarse: torch.Tensor,
                     coarse_features: torch.Tensor) -> torch.Tensor:
    """Copy to each fine point (B, N, 3) the features (B, Q, C) of its nearest coarse point
    (B, Q, 3) -> (B, N, C)."""
    idx = torch.cdist(fine, coarse).argmin(dim=-1)  # (B, N)
    return coarse_features.gather(1, idx.unsqueeze(-1).expand(-1, -1, coarse_features.shape[-1]))
