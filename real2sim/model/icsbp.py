"""Instance-colouring stick-breaking process (IC-SBP, GENESIS-v2) over point embeddings.

Masks: index 0 background, 1..S objects, S+1 the redundant scope; they sum to one per point.
The background seed is a learned embedding vector (our choice: the paper fixes m_0 as the
background but a randomly sampled point seed cannot know which point is background). Object
seeds are sampled from the remaining scope when training (random order, as in GENESIS-v2) and
are the argmax of the remaining scope at inference (deterministic).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from real2sim.model.noise import NoiseSource, rand_rows


@dataclass
class SlotMasks:
    """masks (B, S+2, N) in [0, 1], sum over dim 1 is 1; seed_index (B, S) point index of
    each object seed; seed_points (B, S, 3) table-frame metres of those seeds (T_k of eq. 1)."""

    masks: torch.Tensor
    seed_index: torch.Tensor
    seed_points: torch.Tensor


def embedding_kernel(zeta: torch.Tensor, seed: torch.Tensor, temperature: float) -> torch.Tensor:
    """alpha = exp(-|zeta - seed|^2 / temperature): zeta (B, N, C), seed (B, C) -> (B, N)."""
    return torch.exp(-((zeta - seed.unsqueeze(1)) ** 2).sum(-1) / temperature)


class ICSBP(nn.Module):
    def __init__(self, feature_dim: int, num_slots: int, temperature: float = 1.0):
        super().__init__()
        self.num_slots = num_slots
        self.temperature = temperature
        self.background_seed = nn.Parameter(torch.zeros(feature_dim))

    def forward(self, zeta_seg: torch.Tensor, points: torch.Tensor,
                generator: NoiseSource = None) -> SlotMasks:
        """zeta_seg (B, N, C), points (B, N, 3) table-frame metres -> SlotMasks (S slots).
        Stochastic seeds (drawn with `generator`) iff self.training."""
        b, n, _ = zeta_seg.shape
        scope = torch.ones(b, n, dtype=zeta_seg.dtype, device=zeta_seg.device)
        alpha = embedding_kernel(zeta_seg, self.background_seed.expand(b, -1), self.temperature)
        masks = [scope * alpha]
        scope = scope * (1.0 - alpha)
        seeds = []
        for _ in range(self.num_slots):
            if self.training:
                u = rand_rows((b, n), generator, zeta_seg.device)
                score = scope.detach() * u
            else:
                score = scope.detach()
            idx = score.argmax(dim=1)  # (B,)
            seeds.append(idx)
            seed = zeta_seg[torch.arange(b, device=idx.device), idx]  # (B, C)
            alpha = embedding_kernel(zeta_seg, seed, self.temperature)
            masks.append(scope * alpha)
            scope = scope * (1.0 - alpha)
        masks.append(scope)
        seed_index = torch.stack(seeds, dim=1)  # (B, S)
        seed_points = points.gather(1, seed_index.unsqueeze(-1).expand(-1, -1, 3))
        return SlotMasks(torch.stack(masks, dim=1), seed_index, seed_points)
