"""Tiny occupancy grids and an isolated CoACD cache for the geometry tests."""
from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from real2sim.config import DecompositionConfig
from real2sim.types import OccupancyGrid

VOXEL_M = 0.004


def centred_grid(occupancy: np.ndarray, voxel_m: float = VOXEL_M) -> OccupancyGrid:
    """Grid whose centre is the box-frame origin."""
    origin = -(np.array(occupancy.shape) - 1) / 2 * voxel_m
    return OccupancyGrid(occupancy.astype(np.float32), origin, voxel_m)


def sphere_grid(n: int = 20, radius_vox: float = 7.0) -> OccupancyGrid:
    """Soft sphere: occupancy falls linearly from 1 to 0 across one voxel at the radius, so
    the 0.5 iso-surface sits at the radius (sub-voxel accurate)."""
    idx = np.indices((n, n, n)).astype(float) - (n - 1) / 2
    dist = np.linalg.norm(idx, axis=0)
    return centred_grid(np.clip(radius_vox + 0.5 - dist, 0.0, 1.0))


def l_grid(n: int = 16) -> OccupancyGrid:
    """An L-shaped prism: two 4-voxel-thick bars meeting at a right angle."""
    occ = np.zeros((n, n, n), np.float32)
    occ[2:n - 2, 2:6, 2:n - 2] = 1.0
    occ[2:6, 2:n - 2, 2:n - 2] = 1.0
    return centred_grid(occ)


def box_grid(shape=(10, 6, 8), pad: int = 2) -> OccupancyGrid:
    occ = np.zeros(tuple(s + 2 * pad for s in shape), np.float32)
    occ[pad:pad + shape[0], pad:pad + shape[1], pad:pad + shape[2]] = 1.0
    return centred_grid(occ)


@pytest.fixture
def grids() -> SimpleNamespace:
    """The grid makers above, for tests (test modules are not a package)."""
    return SimpleNamespace(voxel_m=VOXEL_M, centred=centred_grid, sphere=sphere_grid,
                           l_shape=l_grid, box=box_grid)


@pytest.fixture
def dec_cfg(tmp_path, monkeypatch) -> DecompositionConfig:
    """Fast CoACD settings with a per-test cache folder (never the user's cache)."""
    monkeypatch.setenv("REAL2SIM_CACHE_DIR", str(tmp_path / "env_cache"))
    return dataclasses.replace(DecompositionConfig(), cache_dir=str(tmp_path / "coacd"),
                               workers=1)
