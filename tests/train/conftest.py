from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from tiny_dataset import write_tiny_dataset  # noqa: E402

from real2sim.model.config import tiny_model_config  # noqa: E402
from real2sim.train.config import LossWeights, TrainConfig  # noqa: E402


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory) -> Path:
    return write_tiny_dataset(tmp_path_factory.mktemp("tiny") / "data", n_scenes=2, n_views=2)


@pytest.fixture
def tiny_cfg() -> TrainConfig:
    return TrainConfig(model=tiny_model_config(), steps=6, batch_size=1, surface_samples=64,
                       sparsity_samples=32, pool_per_view=128, mask_pairs=64,
                       checkpoint_every=3, log_every=1, lr=3e-3, dbscan_eps_m=0.05,
                       dbscan_min_points=3, losses=LossWeights(mask=1.0))
