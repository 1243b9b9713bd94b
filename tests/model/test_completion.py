"""The carving-conditioned completion net (real2sim/model/completion.py) at tiny sizes."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from real2sim.model.compose import make_voxel_centres
from real2sim.model.completion import (CarvePlanes, CarveVolume, CompletionInputs,
                                       CompletionNet, cube_boxes)
from real2sim.model.completion_config import tiny_completion_config
from real2sim.model.triplane import sample_triplane


def make_inputs(cfg, b: int = 2, seed: int = 0) -> CompletionInputs:
    """B boxes of 6-9 cm at the origin, N points on their top faces, a random binary carving."""
    gen = torch.Generator().manual_seed(seed)
    ext = 0.06 + 0.03 * torch.rand(b, 3, generator=gen)  # (B, 3) metres
    center = torch.zeros(b, 3)
    center[:, 2] = ext[:, 2] / 2
    pts = (torch.rand(b, cfg.input_points, 3, generator=gen) - 0.5) * ext[:, None]
    pts[..., 2] = ext[:, None, 2]  # (B, N, 3) on the top face
    carved = (torch.rand(b, cfg.carve_res ** 3, generator=gen) > 0.5).float()
    return CompletionInputs(pts, torch.rand(b, cfg.input_points, 3, generator=gen),
                            cube_boxes(center, torch.eye(3).expand(b, 3, 3), ext, cfg), carved)


def untrained(b: int, **overrides):
    """(tiny config, a seeded untrained CompletionNet in eval mode, make_inputs of B objects)."""
    cfg = tiny_completion_config(**overrides)
    torch.manual_seed(0)
    return cfg, CompletionNet(cfg).eval(), make_inputs(cfg, b=b)


@pytest.mark.parametrize("volume_channels", [0, 4])
def test_residual_at_initialisation_reproduces_the_carving(volume_channels):
    cfg, model, inputs = untrained(b=2, volume_channels=volume_channels)
    centres = make_voxel_centres(cfg.carve_res).expand(2, -1, -1)  # (B, G_c^3, 3)
    with torch.no_grad():
        out = model(inputs)
        phi_shape = model.shape_occupancy(out, centres)
        phi_object = model.object_occupancy(out, centres)
    assert torch.equal(phi_shape > 0.5, inputs.carved > 0.5)
    assert torch.equal(phi_object > 0.5, out.carved_object > 0.5)
    # confident, not just on the right side of 0.5
    assert float(phi_shape[inputs.carved > 0.5].min()) > 0.9
    assert float(phi_shape[inputs.carved < 0.5].max()) < 0.1


def test_carving_planes_read_the_right_coordinate_pairs():
    g = 8
    vol = torch.zeros(1, g, g, g)  # (B, x, y, z)
    vol[0, 1, 5, 3] = 1.0  # one voxel at x index 1, y index 5, z index 3
    proj = CarvePlanes.project(vol.reshape(1, -1))  # (1, 3, 2, G, G)
    c = (torch.arange(g) + 0.5) / g * 2 - 1
    at = torch.tensor([[[c[1], c[5], c[3]]]])  # (1, 1, 3) the voxel's centre
    feat = sample_triplane(proj, at)  # (1, 3, 1, 2)
    assert torch.allclose(feat[0, :, 0, 1], torch.ones(3))  # every plane's max sees it
    for axis in range(3):  # moving along one axis leaves exactly the plane without it lit
        moved = at.clone()
        moved[0, 0, axis] = c[6]
        lit = sample_triplane(proj, moved)[0, :, 0, 1] > 0.5
        assert lit.tolist() == [axis == 2, axis == 1, axis == 0]


@torch.no_grad()
def test_carving_volume_features_follow_the_carving_in_3d():
    torch.manual_seed(0)
    volume = CarveVolume(4)
    g = 32  # receptive field about 21 cells
    vol = torch.zeros(1, g, g, g)
    vol[0, 2, 20, 12] = 1.0  # x index 2, y index 20, z index 12
    c = (torch.arange(g) + 0.5) / g * 2 - 1
    near = torch.tensor([[[c[2], c[20], c[12]]]])
    far = torch.tensor([[[c[29], c[20], c[12]]]])  # same y and z, 27 cells along x
    def change(points):  # the features' change when the voxel is carved
        return (volume(vol.reshape(1, -1), points) - volume(torch.zeros(1, g ** 3), points)
                ).abs().max()

    seen = float(change(near))
    assert seen > 1e-6  # it sees the voxel where it is (default init: small weights)
    # and not 27 cells away along x (exactly 0 in float64; float32 convolutions round)
    assert float(change(far)) < 0.01 * seen
    # (the x-y and x-z planes would both see it there; a 3D field does not)


@torch.no_grad()
def test_encoder_output_depends_on_its_input_features():
    cfg, model, inputs = untrained(b=1)
    base = model.encode(model.shape_encoder, inputs, inputs.boxes, inputs.carved)
    recoloured = CompletionInputs(inputs.points_table, 1.0 - inputs.colors, inputs.boxes,
                                  inputs.carved)
    other = model.encode(model.shape_encoder, recoloured, inputs.boxes, inputs.carved)
    assert float((base - other).abs().max()) > 1e-3
    uncarved = model.encode(model.shape_encoder, inputs, inputs.boxes,
                            torch.zeros_like(inputs.carved))
    assert float((base - uncarved).abs().max()) > 1e-3


@torch.no_grad()
def test_box_refit_covers_the_observed_points_and_completion():
    cfg, model, inputs = untrained(b=1)
    out = model(inputs)
    half = out.object_boxes.extents[0, 0] / 2 + 1e-4
    local = (inputs.points_table[0] - out.object_boxes.center[0, 0]) \
        @ out.object_boxes.rotation[0, 0]  # (N, 3) box frame
    assert bool((local.abs() <= half).all())
    assert float(out.object_boxes.size[0, 0]) >= float(out.object_boxes.extents.max()) * 1.14


@torch.no_grad()
def test_eval_forward_is_deterministic():
    cfg, model, inputs = untrained(b=2)
    a, b = model(inputs), model(inputs)
    assert torch.equal(a.shape_phi, b.shape_phi)
    assert torch.equal(a.object_planes, b.object_planes)
    assert np.isclose(float(model.iso_level), 0.5)
