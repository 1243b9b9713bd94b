"""Scene composition (paper eqs. 5-6) and the canonical-frame transforms (eq. 1).

Letters (STYLE.md): B batch, S object slots (S + 1 components: the background first),
N points, G shape-voxel resolution.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F


@dataclass
class SlotBoxes:
    """Per-slot canonical frames. center (B, S, 3) table-frame metres = T_k; rotation (B, S, 3, 3)
    table_from_box = R_k; size (B, S) the cube edge b (metres) mapped to [-1, 1];
    extents (B, S, 3) the fitted box's full edge lengths (metres)."""

    center: torch.Tensor
    rotation: torch.Tensor
    size: torch.Tensor
    extents: torch.Tensor


def canonicalise_points(points_table: torch.Tensor, boxes: SlotBoxes) -> torch.Tensor:
    """p_can = 2/b R^-1 (p - T): points_table (B, S, N, 3) metres -> (B, S, N, 3) canonical,
    the box's cube at [-1, 1]^3."""
    rel = points_table - boxes.center.unsqueeze(2)
    local = torch.einsum("bsji,bsnj->bsni", boxes.rotation, rel)  # R^T (p - T), (B, S, N, 3)
    return local * (2.0 / boxes.size)[..., None, None]


def decanonicalise_points(points_can: torch.Tensor, boxes: SlotBoxes) -> torch.Tensor:
    """Inverse of canonicalise_points: (B, S, N, 3) canonical -> (B, S, N, 3) table-frame
    metres."""
    local = points_can * (boxes.size / 2.0)[..., None, None]
    return torch.einsum("bsij,bsnj->bsni", boxes.rotation, local) + boxes.center.unsqueeze(2)


def make_voxel_centres(resolution: int, device=None) -> torch.Tensor:
    """(G^3, 3) voxel centres of [-1, 1]^3 in C order (x slowest, z fastest); centres match
    grid_sample with align_corners=False."""
    c = (torch.arange(resolution, device=device, dtype=torch.float32) + 0.5) / resolution * 2 - 1
    gx, gy, gz = torch.meshgrid(c, c, c, indexing="ij")
    return torch.stack([gx, gy, gz], dim=-1).reshape(-1, 3)


def interpolate_voxels(values: torch.Tensor, points_can: torch.Tensor) -> torch.Tensor:
    """Trilinear interpolation T_tr of a C-order voxel field at canonical points.

    values: (B, G^3) on make_voxel_centres(G); points_can: (B, N, 3) -> (B, N), 0 outside.
    """
    b, n = values.shape
    g = round(n ** (1.0 / 3.0))
    vol = values.view(b, 1, g, g, g)  # (B, 1, D=x, H=y, W=z)
    # grid_sample reads grid[..., 0] along W (our z), [..., 1] along H (y), [..., 2] along D (x)
    grid = points_can.flip(-1).view(b, 1, 1, -1, 3)  # (B, 1, 1, N, 3) as (z, y, x)
    out = F.grid_sample(vol, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    return out.view(b, -1)  # (B, 1, 1, 1, N) -> (B, N)


def compose_scene(sigma: torch.Tensor, colour: torch.Tensor
                  ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """sigma (B, S+1, N) logits, colour (B, S+1, N, 3) in [0, 1] -> phi_scene (B, N) (eq. 5),
    phi_hat (B, S+1, N) = phi_scene * softmax over the S+1 components of sigma,
    colour_scene (B, N, 3) (eq. 6)."""
    phi_scene = torch.tanh(F.softplus(sigma).sum(dim=1))
    phi_hat = phi_scene.unsqueeze(1) * torch.softmax(sigma, dim=1)
    colour_scene = (phi_hat.unsqueeze(-1) * colour).sum(dim=1)
    return phi_scene, phi_hat, colour_scene
