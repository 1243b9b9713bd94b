import numpy as np
import pytest
import torch
from tiny_dataset import tiny_frame

from real2sim.config import BuildConfig, ModelConfig
from real2sim.errors import ConfigError, ModelError
from real2sim.model.backend import perceive_dreamup3d
from real2sim.model.config import tiny_model_config
from real2sim.model.dreamup3d import DreamUp3D
from real2sim.train.checkpoint import save_checkpoint
from real2sim.train.config import TrainConfig
from real2sim.types import RGBDFrame


def perceive(frame: RGBDFrame, cfg: BuildConfig, **kwargs):
    """perceive_dreamup3d with the sub-configs of cfg, as backends.py passes them."""
    return perceive_dreamup3d(frame, cfg.model, cfg.perception, cfg.mesh, seed=cfg.seed, **kwargs)


@pytest.fixture(scope="module")
def tiny_setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("backend")
    frame = tiny_frame(root)
    torch.manual_seed(0)
    cfg = TrainConfig(model=tiny_model_config(num_points=256, num_slots=3))
    ckpt = save_checkpoint(root / "tiny.pt", DreamUp3D(cfg.model), None, 0, cfg)
    return frame, BuildConfig(model=ModelConfig(checkpoint=str(ckpt), device="cpu"))


def test_full_backend_returns_a_consistent_perception_result(tiny_setup):
    frame, cfg = tiny_setup
    result = perceive(frame, cfg)
    assert result.labels.shape == frame.depth_m.shape
    assert (result.labels[frame.depth_m == 0] == -1).all()
    assert result.labels.max() == len(result.objects)
    for k, obj in enumerate(result.objects):
        assert (result.labels.reshape(-1)[obj.pixel_indices] == k + 1).all()
        g = obj.grid.occupancy
        assert g.ndim == 3 and g.shape[0] == g.shape[1] == g.shape[2]
        assert ((g >= 0) & (g <= 1)).all() and obj.latent.shape == (8,)
        assert np.allclose(obj.box.rotation.T @ obj.box.rotation, np.eye(3), atol=1e-5)
    again = perceive(frame, cfg)
    assert np.array_equal(again.labels, result.labels)
    partial = perceive(frame, cfg, observed_fraction=0.3)
    assert partial.labels.shape == frame.depth_m.shape


def test_shape_only_keeps_geometric_segmentation(tiny_setup):
    from real2sim.perception.geometric import perceive_geometric

    frame, cfg = tiny_setup
    geo = perceive_geometric(frame, cfg.perception, complete=False)
    learned = perceive(frame, cfg, shape_only=True)
    assert len(geo.objects) == len(learned.objects) == 2  # the two ray-cast boxes
    assert np.array_equal(geo.labels, learned.labels)
    for a, b in zip(geo.objects, learned.objects):
        assert np.allclose(a.box.center, b.box.center)
        # An untrained tiny GRAF may stay below phi_T: then the observed-only grid is kept.
        assert b.latent is not None
        assert ("learned_completion" in b.flags) != ("learned_shape_fallback" in b.flags)
        if "learned_shape_fallback" in b.flags:
            assert np.array_equal(a.grid.occupancy, b.grid.occupancy)


def test_bad_options_and_checkpoints_raise(tiny_setup, tmp_path):
    frame, cfg = tiny_setup
    with pytest.raises(ConfigError, match="observed_fraction"):
        perceive(frame, cfg, observed_fraction=0.0)
    missing = BuildConfig(model=ModelConfig(checkpoint=str(tmp_path / "none.pt")))
    with pytest.raises(ModelError, match="not found"):
        perceive(frame, missing)


def test_real_capture_runs(real_capture_dirs, tiny_setup):
    from real2sim.config import InputConfig
    from real2sim.io.frame import load_frame

    _, cfg = tiny_setup
    d = real_capture_dirs[0]
    frame = load_frame(d / "color.png", d / "depth.png", None, None, InputConfig())
    result = perceive(frame, cfg)
    assert result.labels.shape == frame.depth_m.shape


def test_grid_below_the_iso_level_is_not_usable():
    import numpy as np

    from real2sim.config import BuildConfig
    from real2sim.model.backend import grid_is_usable
    from real2sim.types import OccupancyGrid

    cfg = BuildConfig()
    faint = OccupancyGrid(np.full((8, 8, 8), 0.4, np.float32), np.zeros(3), 0.004)
    solid = OccupancyGrid(np.full((8, 8, 8), 0.9, np.float32), np.zeros(3), 0.004)
    assert not grid_is_usable(faint, cfg.mesh)
    assert grid_is_usable(solid, cfg.mesh)
