"""config_from_dict, the one dict-to-config loader: defaults, nesting, tuples, clear errors."""
from __future__ import annotations

import pytest

from real2sim.config import BuildConfig, config_from_dict
from real2sim.errors import ConfigError
from real2sim.model.config import DreamUp3DConfig
from real2sim.train.config import TrainConfig


def test_nested_tables_and_lists_become_config_values():
    cfg = config_from_dict(TrainConfig, {"steps": 7, "losses": {"mask": 1},
                                         "model": {"backbone_channels": [8, 16],
                                                   "backbone_radii_m": [0.05, 0.1]}})
    assert cfg.steps == 7 and cfg.losses.mask == 1.0 and isinstance(cfg.losses.mask, float)
    assert cfg.model.backbone_channels == (8, 16)
    assert config_from_dict(BuildConfig, {}) == BuildConfig()


@pytest.mark.parametrize("data, where, fragments", [
    ({"stepz": 1}, "train", ["train: unknown key 'stepz'", "steps"]),
    ({"losses": {"kll": 1.0}}, "train", ["train.losses: unknown key 'kll'", "sparsity"]),
    ({"steps": "many"}, "train", ["train.steps: expected int"]),
    ({"model": {"backbone_channels": 8}}, "train", ["train.model.backbone_channels", "list"]),
    ({"model": 3}, "train", ["train.model: expected a table"]),
])
def test_errors_name_the_key_and_the_valid_keys(data, where, fragments):
    with pytest.raises(ConfigError) as info:
        config_from_dict(TrainConfig, data, where=where)
    for fragment in fragments:
        assert fragment in str(info.value)


def test_dataclass_checks_still_run():
    with pytest.raises(ConfigError, match="same length"):
        config_from_dict(DreamUp3DConfig, {"backbone_channels": [8]})
