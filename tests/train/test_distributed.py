"""Data-parallel training (train/distributed.py): 2 gloo processes on the CPU against one
process with the same global batch.

Why a tolerance: both runs do the same arithmetic per sample (same samples, same per-sample
noise, model/noise.py), but the global batch's gradient is summed in another order (each
rank's batch mean, then DDP's all-reduce average, against one mean over the batch), so it
agrees to float32 rounding (~1e-7 relative), not bit for bit, and AdamW carries that into
the weights. One kind of weight is left out: the KPConv bias of a block whose GroupNorm has
one channel a group. The norm cancels that bias exactly, so its true gradient is 0 and all it
gets is rounding noise (~1e-8), which AdamW's division by sqrt(v) turns into steps of ~lr in a
random direction. Those biases differ between any two summation orders and no output depends
on them; the test checks the outputs as well.
"""
import dataclasses
import json
from pathlib import Path

import pytest
import torch

from real2sim.errors import ConfigError, DataError
from real2sim.model.dreamup3d import DreamUp3D
from real2sim.model.kpconv import KPBlock
from real2sim.model.noise import BatchShare, rand_rows, randn_rows
from real2sim.train import distributed
from real2sim.train.checkpoint import load_checkpoint
from real2sim.train.config import TrainConfig
from real2sim.train.data import SceneSamples
from real2sim.train.distributed import check_devices, launch_training
from real2sim.train.loop import train

ATOL = 1e-5


def inert_biases(model: DreamUp3D) -> set[str]:
    """Names of the KPConv biases that the block's GroupNorm cancels exactly (one channel a
    group: the norm subtracts each channel's own mean)."""
    return {f"{name}.conv.bias" for name, module in model.named_modules()
            if isinstance(module, KPBlock) and module.norm.num_groups == module.norm.num_channels}


def model_output(cache: Path, cfg, state_dict) -> dict[str, torch.Tensor]:
    """Eval-mode outputs of the weights on the first cached training sample."""
    model = DreamUp3D(cfg.model)
    model.load_state_dict(state_dict)
    model.eval()
    sample = SceneSamples(cache, cfg)[0]
    with torch.no_grad():
        out = model(sample["points"][None], sample["colors"][None])
    return {"masks": out.masks, "shape_phi": out.shape_phi,
            "object_voxel_phi": out.object_voxel_phi}


def test_shared_noise_gives_each_rank_the_single_process_rows():
    def gen():
        return torch.Generator().manual_seed(3)

    whole = torch.rand((4, 5), generator=gen())
    halves = [rand_rows((2, 5), BatchShare(gen(), off, 2, 4), torch.device("cpu"))
              for off in (0, 2)]
    assert torch.equal(torch.cat(halves), whole)
    slots = randn_rows((2 * 3, 7), BatchShare(gen(), 2, 2, 4), torch.device("cpu"))  # (B*S, L)
    assert torch.equal(slots, torch.randn((4 * 3, 7), generator=gen())[6:])


@pytest.mark.slow  # two spawned ranks twice: ~10 s on an idle 2-core CPU, 35 s when shared
def test_two_gloo_processes_match_one_process_with_the_same_global_batch(
        tiny_data, tiny_cfg, tmp_path):
    cfg = dataclasses.replace(tiny_cfg, steps=3, batch_size=2, checkpoint_every=2)
    single = load_checkpoint(train(tiny_data, cfg, tmp_path / "one"))
    # two ranks to step 2, then two ranks resume the same checkpoint to step 3
    launch_training(train, tiny_data, dataclasses.replace(cfg, steps=2), tmp_path / "two",
                    resume=True, progress=None, devices=2)
    records = []
    path = launch_training(train, tiny_data, cfg, tmp_path / "two", resume=True,
                           progress=records.append, devices=2)
    double = load_checkpoint(path)
    assert double["step"] == 3 and [r["step"] for r in records if "step" in r] == [3]
    initial = DreamUp3D(cfg.model).state_dict()
    moved = max(float((single["state_dict"][k] - initial[k]).abs().max()) for k in initial)
    assert moved > 100 * ATOL  # training changed the weights far beyond the tolerance
    inert = inert_biases(DreamUp3D(cfg.model))
    assert inert and inert < set(initial)
    for key, value in single["state_dict"].items():
        if key not in inert:
            assert torch.allclose(double["state_dict"][key], value, atol=ATOL), key
    cache = next((tmp_path / "one" / "cache").glob("*.pt"))
    outputs = [model_output(cache, cfg, state["state_dict"]) for state in (single, double)]
    for name in ("masks", "shape_phi", "object_voxel_phi"):
        assert torch.allclose(outputs[0][name], outputs[1][name], atol=ATOL), name
    one_log = [json.loads(x) for x in (tmp_path / "one" / "log.jsonl").read_text().splitlines()]
    two_log = [json.loads(x) for x in (tmp_path / "two" / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in two_log] == [1, 2, 3]  # rank 0 alone wrote the log
    for a, b in zip(one_log, two_log):
        assert a["total"] == pytest.approx(b["total"], abs=1e-4)  # the global batch's loss


def test_an_error_of_a_rank_is_raised_by_the_launcher(tiny_cfg, tmp_path):
    # rank 0 fails reading the data set while rank 1 waits for its cache
    with pytest.raises(DataError, match="data set folder does not exist"):
        launch_training(train, tmp_path / "missing", dataclasses.replace(tiny_cfg, batch_size=2),
                        tmp_path / "r", resume=True, progress=None, devices=2)


def test_bad_device_counts_are_config_errors(monkeypatch):
    with pytest.raises(ConfigError, match="--devices 0"):
        check_devices(0, "cpu")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    with pytest.raises(ConfigError, match="--devices 4 with NCCL but 1 GPU"):
        check_devices(4, "auto")
    check_devices(4, "cpu")  # gloo: any number of CPU processes
    with pytest.raises(ConfigError, match="batch_size 3 does not split evenly over 2"):
        launch_training(train, Path("unused"), TrainConfig(batch_size=3, device="cpu"),
                        Path("unused"), True, None, devices=2)


def test_a_torchrun_environment_joins_its_group(tiny_data, tiny_cfg, tmp_path, monkeypatch):
    env = {"RANK": "0", "WORLD_SIZE": "1", "LOCAL_RANK": "0", "MASTER_ADDR": "127.0.0.1",
           "MASTER_PORT": str(distributed.free_port())}
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    seen = []

    def probe(data_dir, cfg, out_dir, resume, progress):
        seen.append((distributed.world_size(), torch.distributed.get_backend()))
        return out_dir

    cfg = dataclasses.replace(tiny_cfg, device="cpu")
    assert launch_training(probe, tiny_data, cfg, tmp_path, True, None) == tmp_path
    assert seen == [(1, "gloo")] and not torch.distributed.is_initialized()
    with pytest.raises(ConfigError, match="torchrun started 1 processes"):
        launch_training(probe, tiny_data, cfg, tmp_path, True, None, devices=2)
