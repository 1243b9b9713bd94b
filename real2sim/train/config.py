"""Training hyper-parameters; loadable from TOML (configs/small_cpu.toml, configs/full_gpu.toml).

A TOML file has top-level training keys and a [model] table with DreamUp3DConfig keys.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

from real2sim.config import config_from_dict, load_config
from real2sim.train.checks import COMMON_BOUNDS, check_bounds
from real2sim.model.config import (DBSCAN_EPS_M, DBSCAN_MIN_POINTS, WORKSPACE_HALF_M,
                                   WORKSPACE_TOP_M, DreamUp3DConfig)

T = TypeVar("T")


@dataclass(frozen=True)
class LossWeights:
    obs: float = 1.0  # L_obs, colour + occupancy likelihood at surface samples (paper: 1)
    empty: float = 1.0  # L_empty, background empty rays + object empty voxels (paper: 1)
    shape: float = 1.0  # L_shape, object-GRAF -> shape-GRAF self-distillation (paper: 1)
    att: float = 1.0  # L_att, IC-SBP masks vs GRAF component weights (paper: 1)
    sparsity: float = 0.01  # L_sparsity, Cauchy prior on density (PlenOctrees uses 1e-2..1e-4)
    mask: float = 0.0  # auxiliary mask supervision from synth masks; NOT in the paper (0 = off)
    kl: float = 0.0  # KL(q(z_k) || N(0, I)); the paper lists no KL term (0 = off)


@dataclass(frozen=True)
class TrainConfig:
    model: DreamUp3DConfig = field(default_factory=DreamUp3DConfig)
    losses: LossWeights = field(default_factory=LossWeights)
    seed: int = 0  # seeds torch, the sampler and the IC-SBP seeds
    steps: int = 2000  # optimiser steps in total (resume continues up to this)
    batch_size: int = 2  # scenes per step
    lr: float = 5e-4  # AdamW learning rate
    weight_decay: float = 1e-4  # AdamW weight decay
    grad_clip: float = 5.0  # global gradient-norm clip
    surface_samples: int = 1024  # N_r surface (and as many empty) samples per scene per step
    sparsity_samples: int = 512  # uniform samples in the scene volume for L_sparsity
    pool_per_view: int = 2048  # cached surface pixels per view (sampled from per step)
    depth_stride: int = 4  # supervision depth maps are kept at 1/stride resolution
    empty_margin_m: float = 0.01  # a voxel is empty if this far in front of the observed depth
    mask_pairs: int = 512  # point pairs per scene for the auxiliary mask loss
    workspace_half_m: float = WORKSPACE_HALF_M  # input crop |x|, |y| <= this, metres
    workspace_top_m: float = WORKSPACE_TOP_M  # and -0.05 <= z <= this
    dbscan_eps_m: float = DBSCAN_EPS_M  # DBSCAN radius of the input noise filter
    dbscan_min_points: int = DBSCAN_MIN_POINTS  # DBSCAN core size; the rest are dropped
    checkpoint_every: int = 100  # steps between checkpoints
    log_every: int = 10  # steps between log.jsonl lines
    max_scenes: int = 0  # use only the first this many scenes (0 = all)
    time_budget_s: float = 0.0  # stop (with a checkpoint) after this much wall time; 0 = off
    device: str = "auto"  # "auto" | "cpu" | "cuda"
    threads: int = 1  # torch CPU threads (the team shares two cores)


def load_train_config(path: str | Path) -> TrainConfig:
    """Read a TOML training config (see configs/small_cpu.toml)."""
    cfg = load_config(path, base=TrainConfig())
    check_bounds(cfg, path, COMMON_BOUNDS + (
        ("grad_clip", 0.0, False), ("surface_samples", 1, True), ("sparsity_samples", 1, True),
        ("pool_per_view", 1, True), ("depth_stride", 1, True), ("max_scenes", 0, True)))
    return cfg


def config_to_json(cfg) -> str:
    """Any training config (a frozen dataclass) as the sorted JSON text checkpoints store."""
    return json.dumps(dataclasses.asdict(cfg), sort_keys=True)


def config_from_json(cls: type[T], text: str) -> T:
    """The `cls` training config of a checkpoint's JSON text (ConfigError when it does not fit)."""
    return config_from_dict(cls, json.loads(text), where="checkpoint config")


train_config_to_json = config_to_json


def train_config_from_json(text: str) -> TrainConfig:
    return config_from_json(TrainConfig, text)
