"""Training noise that does not depend on how a batch is split between processes.

A training step draws its noise (IC-SBP seed scores, the latent z noise, L_obs's Bernoulli
draws, the mask-loss point pairs) from one torch.Generator seeded by the step. A plain
`torch.rand(B, ...)` gives sample j other numbers at batch size B than at B / 2, so
data-parallel ranks that each hold B / N samples would train on other noise than one
process holding all B. A BatchShare draws every tensor at the global batch size and keeps
the rows of this process's samples: each sample sees the numbers it would see in one
process. The extra draws are small next to the network (a few (B, N) tensors a step).

The draw functions take `source`: a BatchShare, a plain torch.Generator (the whole batch is
here) or None (torch's global generator).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Union

import torch


@dataclass(frozen=True)
class BatchShare:
    """This process holds samples [offset, offset + size) of a global batch of `total`."""

    generator: torch.Generator
    offset: int
    size: int
    total: int


NoiseSource = Union[BatchShare, torch.Generator, None]


def draw_rows(sample: Callable[[tuple[int, ...], torch.Generator | None], torch.Tensor],
              shape: tuple[int, ...], source: NoiseSource) -> torch.Tensor:
    """sample(shape, generator) for a tensor whose first axis runs over this process's samples
    (shape[0] = size x k, sample-major: (B, ...) or (B*S, ...)), drawn at the global size."""
    if not isinstance(source, BatchShare):
        return sample(tuple(shape), source)
    per_sample, rest = shape[0] // source.size, tuple(shape[1:])
    full = sample((source.total * per_sample, *rest), source.generator)
    return full[source.offset * per_sample:(source.offset + source.size) * per_sample]


def rand_rows(shape: tuple[int, ...], source: NoiseSource, device: torch.device
              ) -> torch.Tensor:
    """Uniform [0, 1) float32 of `shape` (see draw_rows)."""
    return draw_rows(lambda s, g: torch.rand(s, generator=g, device=device), shape, source)


def randn_rows(shape: tuple[int, ...], source: NoiseSource, device: torch.device
               ) -> torch.Tensor:
    """Standard normal float32 of `shape` (see draw_rows)."""
    return draw_rows(lambda s, g: torch.randn(s, generator=g, device=device), shape, source)


def randint_rows(high: int, shape: tuple[int, ...], source: NoiseSource,
                 device: torch.device) -> torch.Tensor:
    """Integers in [0, high) of `shape` (see draw_rows)."""
    return draw_rows(lambda s, g: torch.randint(0, high, s, generator=g, device=device),
                     shape, source)
