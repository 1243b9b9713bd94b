import pytest
import torch

from real2sim.errors import ModelError
from real2sim.model.dreamup3d import DreamUp3D
from real2sim.train import checkpoint as ckpt_mod
from real2sim.train.checkpoint import (export_checkpoint, load_checkpoint, load_model,
                                       save_checkpoint)


def test_round_trip_restores_weights_step_and_config(tiny_cfg, tmp_path):
    torch.manual_seed(0)
    model = DreamUp3D(tiny_cfg.model)
    opt = torch.optim.AdamW(model.parameters())
    model(torch.rand(1, 64, 3), torch.rand(1, 64, 3)).shape_phi.sum().backward()
    opt.step()
    path = save_checkpoint(tmp_path / "c.pt", model, opt, 7, tiny_cfg)
    data = load_checkpoint(path)
    assert set(data) == {"state_dict", "optimizer", "step", "config"}
    assert data["step"] == 7 and isinstance(data["config"], str)
    loaded, cfg, step = load_model(path)
    assert cfg == tiny_cfg and step == 7 and not loaded.training
    for key, value in model.state_dict().items():
        assert torch.equal(value, loaded.state_dict()[key]), key
    opt2 = torch.optim.AdamW(loaded.parameters())
    opt2.load_state_dict(data["optimizer"])
    small = export_checkpoint(path, tmp_path / "asset.pt")
    assert load_checkpoint(small)["optimizer"] == {}
    assert small.stat().st_size < path.stat().st_size


def test_a_crash_during_save_keeps_the_previous_checkpoint(tiny_cfg, tmp_path, monkeypatch):
    model = DreamUp3D(tiny_cfg.model)
    path = save_checkpoint(tmp_path / "c.pt", model, None, 1, tiny_cfg)
    before = path.read_bytes()

    def broken_save(obj, f, *args, **kwargs):
        with open(f, "wb") as fh:
            fh.write(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(ckpt_mod.torch, "save", broken_save)
    with pytest.raises(OSError):
        save_checkpoint(path, model, None, 2, tiny_cfg)
    assert path.read_bytes() == before
    assert load_checkpoint(path)["step"] == 1


def test_corrupt_or_missing_checkpoints_raise_model_error(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        load_checkpoint(tmp_path / "none.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ModelError, match="corrupt"):
        load_checkpoint(bad)
    torch.save({"state_dict": {}}, tmp_path / "partial.pt")
    with pytest.raises(ModelError, match="lacks"):
        load_checkpoint(tmp_path / "partial.pt")
