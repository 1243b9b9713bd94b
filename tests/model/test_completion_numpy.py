"""The NumPy inference of the completion net (real2sim/model/completion_numpy.py) held to the
torch net it replaces in builds, op by op and end to end."""
from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from real2sim.errors import ModelError
from real2sim.model import numpy_ops
from real2sim.model.completion import CompletionInputs, CompletionNet
from real2sim.model.completion import cube_boxes as torch_cube_boxes
from real2sim.model.completion_config import tiny_completion_config
from real2sim.model.completion_numpy import NumpyCompletionNet, NumpyRunner, cube_boxes
from real2sim.model.compose import interpolate_voxels
from real2sim.model.kpconv import find_neighbours

REPO = Path(__file__).resolve().parents[2]
SHIPPED_PT = REPO / "assets/models/dreamup3d_completion.pt"
SHIPPED_NPZ = REPO / "assets/models/dreamup3d_completion.npz"


def test_plane_sampling_matches_grid_sample_inside_and_outside():
    gen = torch.Generator().manual_seed(0)
    plane = torch.randn(1, 5, 7, 9, generator=gen)  # (1, C, H, W)
    uv = torch.rand(1, 1, 300, 2, generator=gen) * 2.6 - 1.3  # some outside [-1, 1]
    want = F.grid_sample(plane, uv, mode="bilinear", padding_mode="zeros",
                         align_corners=False)[0, :, 0].T  # (N, C)
    got = numpy_ops.sample_plane(plane[0].numpy(), uv[0, 0, :, 0].numpy(), uv[0, 0, :, 1].numpy())
    assert np.abs(got - want.numpy()).max() < 1e-5


def test_trilinear_matches_interpolate_voxels():
    gen = torch.Generator().manual_seed(1)
    values = torch.rand(1, 6 ** 3, generator=gen)
    points = torch.rand(1, 400, 3, generator=gen) * 2.4 - 1.2
    want = interpolate_voxels(values, points)[0].numpy()
    assert np.abs(numpy_ops.trilinear(values[0].numpy(), points[0].numpy()) - want).max() < 1e-5


@pytest.mark.parametrize("size", [(16, 16), (32, 32), (11, 7)])
def test_resize_matches_interpolate(size):
    x = torch.randn(2, 3, 8, 8, generator=torch.Generator().manual_seed(2))
    want = F.interpolate(x, size=size, mode="bilinear", align_corners=False)
    got = numpy_ops.resize_bilinear(x.numpy(), *size)
    assert got.shape == tuple(want.shape) and np.abs(got - want.numpy()).max() < 1e-5
    doubled = F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=False)
    assert np.abs(numpy_ops.resize_bilinear(x.numpy(), 16, 16) - doubled.numpy()).max() < 1e-5


def test_conv_and_group_norm_match_torch():
    torch.manual_seed(3)
    conv, norm = nn.Conv2d(4, 6, 3, padding=1), nn.GroupNorm(2, 6)
    nn.init.normal_(norm.weight)
    nn.init.normal_(norm.bias)
    x = torch.randn(2, 4, 5, 7)
    with torch.no_grad():
        want_conv = conv(x).numpy()
        feats = torch.randn(2, 30, 6)  # (B, N, C), normalised over C groups and N
        want_norm = norm(feats.transpose(1, 2)).transpose(1, 2).numpy()
    got = numpy_ops.conv2d_3x3(x.numpy(), conv.weight.detach().numpy(), conv.bias.detach().numpy())
    assert np.abs(got - want_conv).max() < 1e-5
    got = numpy_ops.group_norm(feats.numpy(), 2, norm.weight.detach().numpy(),
                               norm.bias.detach().numpy())
    assert np.abs(got - want_norm).max() < 1e-4


@pytest.mark.parametrize("stride, dilation", [(1, 1), (2, 1), (1, 2)])
def test_conv3d_matches_torch(stride, dilation):
    torch.manual_seed(7)
    conv = nn.Conv3d(3, 5, 3, stride=stride, padding=dilation, dilation=dilation)
    x = torch.randn(1, 3, 8, 6, 7)
    with torch.no_grad():
        want = conv(x)[0].numpy()
    got = numpy_ops.conv3d_3x3x3(x[0].numpy(), conv.weight.detach().numpy(),
                                 conv.bias.detach().numpy(), stride, dilation)
    assert got.shape == want.shape and np.abs(got - want).max() < 1e-5


def test_border_sampling_matches_grid_sample_inside_and_outside():
    gen = torch.Generator().manual_seed(8)
    volume = torch.randn(1, 4, 5, 6, 7, generator=gen)  # (1, C, x, y, z)
    points = torch.rand(1, 500, 3, generator=gen) * 2.6 - 1.3  # some outside [-1, 1]
    want = F.grid_sample(volume, points.flip(-1).view(1, 1, 1, -1, 3), mode="bilinear",
                         padding_mode="border", align_corners=False).flatten(2)[0].T
    got = numpy_ops.trilinear_border(volume[0].numpy(), points[0].numpy())
    assert np.abs(got - want.numpy()).max() < 1e-5
    coords = np.linspace(-1.2, 1.2, 9).astype(np.float32)
    grid = np.stack(np.meshgrid(coords, coords, coords, indexing="ij"), -1).reshape(-1, 3)
    mats = [numpy_ops.border_matrix(coords, g) for g in (5, 6, 7)]
    separable = np.einsum("ai,bj,ck,vijk->abcv", *mats, volume[0].numpy()).reshape(-1, 4)
    assert np.abs(separable - numpy_ops.trilinear_border(volume[0].numpy(), grid)).max() < 1e-5


def test_neighbours_match_kpconv():
    gen = torch.Generator().manual_seed(4)
    support = torch.rand(2, 200, 3, generator=gen)
    query = support[:, ::4]
    idx, valid = find_neighbours(query, support, 16, 0.15)
    got_idx, got_valid = numpy_ops.nearest_neighbours(query.numpy(), support.numpy(), 16, 0.15)
    assert np.array_equal(np.sort(got_idx, -1), np.sort(idx.numpy(), -1))
    assert got_valid.sum() == valid.sum()


def make_inputs(cfg, b: int, seed: int) -> CompletionInputs:
    """B boxes of 6-9 cm at yaws up to 90 degrees, N points on their top faces, a random
    binary carving."""
    gen = torch.Generator().manual_seed(seed)
    ext = 0.06 + 0.03 * torch.rand(b, 3, generator=gen)  # (B, 3) metres
    center = torch.zeros(b, 3)
    center[:, 2] = ext[:, 2] / 2
    yaw = torch.rand(b, generator=gen) * 1.57
    cos, sin, zero, one = torch.cos(yaw), torch.sin(yaw), torch.zeros(b), torch.ones(b)
    rotation = torch.stack([cos, -sin, zero, sin, cos, zero, zero, zero, one], -1).view(b, 3, 3)
    local = (torch.rand(b, cfg.input_points, 3, generator=gen) - 0.5) * ext[:, None]
    local[..., 2] = ext[:, None, 2] / 2  # on the top face
    pts = local @ rotation.transpose(1, 2) + center[:, None]  # (B, N, 3)
    carved = (torch.rand(b, cfg.carve_res ** 3, generator=gen) > 0.5).float()
    return CompletionInputs(pts, torch.rand(b, cfg.input_points, 3, generator=gen),
                            torch_cube_boxes(center, rotation, ext, cfg), carved)


def random_net(**overrides) -> CompletionNet:
    """A tiny net whose residual decoders are not zero (an untrained one only copies the
    carving, which would hide a wrong decoder)."""
    torch.manual_seed(5)
    net = CompletionNet(tiny_completion_config(**overrides))
    for graf in (net.shape_graf, net.object_graf):
        nn.init.normal_(graf.mlp[-1].weight, std=0.5)
        if graf.carve_volume is not None:
            nn.init.normal_(graf.volume_mlp[-1].weight, std=0.5)
    return net.eval()


def numpy_twin(net: CompletionNet) -> NumpyCompletionNet:
    return NumpyCompletionNet(net.cfg, {k: v.numpy() for k, v in net.state_dict().items()})


@pytest.mark.parametrize("volume_channels", [0, 4])
def test_forward_and_object_grid_match_the_torch_net(volume_channels):
    net = random_net(volume_channels=volume_channels)
    inputs = make_inputs(net.cfg, b=3, seed=6)
    with torch.no_grad():
        want = net(inputs)
    boxes = inputs.boxes
    got = numpy_twin(net).forward(
        inputs.points_table.numpy(), inputs.colors.numpy(),
        cube_boxes(boxes.center[:, 0].numpy(), boxes.rotation[:, 0].numpy(),
                   boxes.extents[:, 0].numpy(), net.cfg), inputs.carved.numpy())
    assert np.abs(got.object_boxes.center - want.object_boxes.center[:, 0].numpy()).max() < 1e-5
    assert np.abs(got.object_boxes.size - want.object_boxes.size[:, 0].numpy()).max() < 1e-5
    assert np.abs(got.carved_object - want.carved_object.numpy()).max() < 1e-5
    assert np.abs(got.z_mu - want.z_mu.numpy()).max() < 1e-4
    assert np.abs(got.object_planes - want.object_planes.numpy()).max() < 1e-4
    cells = 10
    c = (torch.arange(cells, dtype=torch.float32) + 0.5) / cells * 2 - 1
    grid = torch.stack(torch.meshgrid(c, c, c, indexing="ij"), -1).reshape(1, -1, 3)
    for i in range(3):
        with torch.no_grad():
            sigma = net.object_graf.query(want.object_planes[i:i + 1],
                                          want.carved_object[i:i + 1], grid)[0]
        mine = numpy_twin(net).query_grid(got, i, cells)
        assert np.abs(mine.reshape(-1) - sigma.numpy()).max() < 1e-4
        assert sigma.std() > 0.1  # the decoder is not a constant: the check has teeth
    if volume_channels:  # the 3D branch changes the answer, so dropping it would be caught
        state = {k: v.numpy() for k, v in net.state_dict().items()}
        state["object_graf.volume_mlp.4.weight"] = np.zeros_like(
            state["object_graf.volume_mlp.4.weight"])
        without = NumpyCompletionNet(net.cfg, state).query_grid(got, 0, cells)
        assert np.abs(without - numpy_twin(net).query_grid(got, 0, cells)).max() > 0.05


@pytest.mark.skipif(not SHIPPED_PT.is_file(), reason="shipped completion weights absent")
def test_shipped_npz_holds_the_shipped_checkpoint():
    from real2sim.model.completion_io import read_npz_weights
    from real2sim.model.completion_torch import read_torch_weights
    cfg_pt, state_pt, step_pt = read_torch_weights(SHIPPED_PT)
    cfg_npz, state_npz, step_npz = read_npz_weights(SHIPPED_NPZ)
    assert (cfg_npz, step_npz) == (cfg_pt, step_pt)
    assert state_npz.keys() == state_pt.keys()
    assert all(np.array_equal(state_npz[k], state_pt[k]) for k in state_pt)


def test_export_then_numpy_runner_gives_the_torch_shapes(tmp_path):
    from real2sim.model.completion_io import read_npz_weights
    from real2sim.model.completion_torch import TorchRunner, export_completion_weights
    from real2sim.model.weights import save_weights
    from real2sim.train.completion_loop import CompletionTrainConfig, config_to_json
    net = random_net()
    ckpt = save_weights(tmp_path / "net.pt", net, 7, config_to_json(
        CompletionTrainConfig(model=net.cfg)))
    cfg, state, step = read_npz_weights(export_completion_weights(ckpt, tmp_path / "net.npz"))
    assert step == 7 and cfg == net.cfg
    objects = fake_objects(net.cfg)
    numpy_shapes = NumpyRunner(cfg, state).learned_shapes(objects, 0, 0.004)
    torch_shapes = TorchRunner(net, torch.device("cpu")).learned_shapes(objects, 0, 0.004)
    for a, b in zip(numpy_shapes, torch_shapes):
        assert np.allclose(a.box.center, b.box.center, atol=1e-5)
        assert a.grid.occupancy.shape == b.grid.occupancy.shape
        assert np.abs(a.grid.occupancy - b.grid.occupancy).max() < 1e-4
    with pytest.raises(ModelError, match=".npz"):
        export_completion_weights(ckpt, tmp_path / "net.bin")


def fake_objects(cfg):
    """Two ObjectEstimates with points on the top of a 6 cm box and a solid carving."""
    from real2sim.types import ObjectEstimate, OccupancyGrid, OrientedBox
    rng = np.random.default_rng(0)
    objects = []
    for k in range(2):
        ext = np.array([0.06, 0.05 + 0.01 * k, 0.07])
        pts = (rng.random((300, 3)) - 0.5) * ext
        pts[:, 2] = ext[2]
        grid = OccupancyGrid(np.ones((15, 15, 18), np.float32), -ext / 2 + 0.002, 0.004)
        box = OrientedBox(center=np.array([0.1 * k, 0.0, ext[2] / 2]), rotation=np.eye(3),
                          extents=ext)
        objects.append(ObjectEstimate(points_table=pts + box.center * [1, 1, 0],
                                      colors=rng.random((300, 3)), box=box, grid=grid,
                                      pixel_indices=np.arange(300), flags=[]))
    return objects


def test_a_default_build_of_the_learned_backend_never_imports_torch(tmp_path):
    script = (
        "import sys\n"
        "from pathlib import Path\n"
        "sys.path.insert(0, %r)\n"
        "from tiny_dataset import tiny_frame\n"
        "from real2sim.config import BuildConfig\n"
        "from real2sim.backends import perceive_dreamup3d_completion\n"
        "out = perceive_dreamup3d_completion(tiny_frame(Path(%r)), BuildConfig())\n"
        "assert any('learned_completion' in o.flags for o in out.objects), 'not learned'\n"
        "print('torch' in sys.modules)\n") % (str(REPO / "tests" / "train"), str(tmp_path))
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            cwd=REPO)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "False"


def test_the_runtime_name_is_checked():
    from real2sim.config import ModelConfig
    from real2sim.errors import ConfigError
    from real2sim.model.completion_backend import completion_runner
    with pytest.raises(ConfigError, match="numpy, torch"):
        completion_runner(replace(ModelConfig(), completion_runtime="onnx"))
