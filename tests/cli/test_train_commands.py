"""`real2sim train`'s progress lines and `real2sim export-checkpoint`."""
from __future__ import annotations

from typer.testing import CliRunner

from real2sim.model.config import tiny_model_config
from real2sim.model.dreamup3d import DreamUp3D
from real2sim.train.checkpoint import load_checkpoint, save_checkpoint
from real2sim.train.config import TrainConfig
from real2sim_cli import data_commands  # noqa: F401  registers synth/eval/train
from real2sim_cli.main import app
from real2sim_cli.train_commands import format_record, is_shown


def test_progress_lines_show_each_loss_term_and_the_cache():
    record = {"step": 20, "total": -1.5, "obs": -2.0, "att": 0.25, "elapsed_s": 12.4}
    assert format_record(record) == "step 20 total=-1.5000 obs=-2.0000 att=0.2500 (12 s)"
    assert format_record({"cache_scene": 25, "of": 30}) == "caching scene 25/30"
    assert is_shown(record, 10) and not is_shown({**record, "step": 21}, 10)
    assert is_shown({"cache_scene": 30, "of": 30}, 10)
    assert not is_shown({"cache_scene": 3, "of": 30}, 10)


def test_export_checkpoint_drops_the_optimizer(tmp_path):
    import torch

    cfg = TrainConfig(model=tiny_model_config())
    model = DreamUp3D(cfg.model)
    opt = torch.optim.AdamW(model.parameters())
    src = save_checkpoint(tmp_path / "c.pt", model, opt, 3, cfg)
    result = CliRunner().invoke(app, ["export-checkpoint", str(src), str(tmp_path / "a.pt")])
    assert result.exit_code == 0, result.output
    assert load_checkpoint(tmp_path / "a.pt")["optimizer"] == {}
    missing = CliRunner().invoke(app, ["export-checkpoint", str(tmp_path / "none.pt"),
                                       str(tmp_path / "b.pt")])
    assert missing.exit_code != 0 and "real2sim train" in missing.output


def test_train_refuses_a_bad_device_count_in_one_line(tmp_path):
    config = tmp_path / "cpu.toml"
    config.write_text('device = "cpu"\nbatch_size = 2\n')
    for devices, message in (("0", "--devices 0: give 1 or more processes"),
                             ("4", "batch_size 2 does not split evenly over 4")):
        result = CliRunner().invoke(app, ["train", str(tmp_path), "--config", str(config),
                                          "--out", str(tmp_path / "r"), "--devices", devices])
        assert result.exit_code == 6, result.output  # ConfigError
        assert message in result.output and "Traceback" not in result.output
