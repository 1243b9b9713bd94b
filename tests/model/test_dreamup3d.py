import numpy as np
import torch

from real2sim.model.compose import (SlotBoxes, canonicalise_points, compose_scene,
                                    decanonicalise_points, interpolate_voxels,
                                    make_voxel_centres)
from real2sim.model.config import tiny_model_config
from real2sim.model.dreamup3d import DreamUp3D, fit_slot_box


def scene_points(b=2, n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    pts = torch.rand(b, n, 3, generator=g) * torch.tensor([0.4, 0.4, 0.1]) - torch.tensor(
        [0.2, 0.2, 0.0])
    return pts, torch.rand(b, n, 3, generator=g)


def test_forward_shapes():
    torch.manual_seed(0)
    cfg = tiny_model_config()
    model = DreamUp3D(cfg).eval()
    pts, cols = scene_points()
    out = model(pts, cols)
    s, g3 = cfg.num_slots, cfg.shape_voxels ** 3
    assert out.masks.shape == (2, s + 2, 64)
    assert torch.allclose(out.masks.sum(1), torch.ones(2, 64), atol=1e-5)
    assert out.shape_phi.shape == (2, s, g3) and out.distill_target.shape == (2, s, g3)
    assert out.object_voxel_table.shape == (2, s, g3, 3)
    assert out.z_mu.shape == (2, s, cfg.latent_dim)
    assert out.object_boxes.rotation.shape == (2, s, 3, 3)
    phi_scene, phi_hat, colour, sigma, col_k = model.render_points(out, pts[:, :10])
    assert phi_scene.shape == (2, 10) and phi_hat.shape == (2, s + 1, 10)
    assert colour.shape == (2, 10, 3) and sigma.shape == (2, s + 1, 10)
    # the background is restricted to the table slab: nothing of it above
    high = pts[:, :10].clone()
    high[..., 2] = 0.2
    assert (model.query_scene(out, high)[0][:, 0] < -10).all()


def test_eval_forward_is_deterministic():
    torch.manual_seed(0)
    model = DreamUp3D(tiny_model_config()).eval()
    pts, cols = scene_points()
    a, b = model(pts, cols), model(pts, cols)
    assert torch.equal(a.masks, b.masks) and torch.equal(a.z_mu, b.z_mu)


def test_composition_follows_eqs_5_and_6():
    sigma = torch.tensor([[[0.0], [2.0], [-3.0]]])  # (B=1, K=3, P=1)
    colour = torch.tensor([[[[1.0, 0, 0]], [[0, 1.0, 0]], [[0, 0, 1.0]]]])
    phi_scene, phi_hat, col = compose_scene(sigma, colour)
    expected = torch.tanh(torch.nn.functional.softplus(sigma).sum())
    assert torch.allclose(phi_scene, expected.view(1, 1))
    assert torch.allclose(phi_hat.sum(1), phi_scene)
    assert torch.allclose(col[0, 0], phi_hat[0, :, 0])


def test_canonicalisation_round_trip_and_eq_1():
    rot = torch.tensor([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]).view(1, 1, 3, 3)
    boxes = SlotBoxes(torch.tensor([[[0.1, 0.2, 0.05]]]), rot, torch.tensor([[0.2]]),
                      torch.full((1, 1, 3), 0.1))
    p = torch.tensor([[[[0.1, 0.3, 0.05]]]])  # 0.1 m along table y = box x
    can = canonicalise_points(p, boxes)
    assert torch.allclose(can, torch.tensor([[[[1.0, 0.0, 0.0]]]]), atol=1e-6)
    assert torch.allclose(decanonicalise_points(can, boxes), p, atol=1e-6)


def test_trilinear_interpolation_reads_voxel_centres_in_c_order():
    g = 4
    centres = make_voxel_centres(g)
    values = torch.arange(g ** 3, dtype=torch.float32).unsqueeze(0)
    assert torch.allclose(interpolate_voxels(values, centres.unsqueeze(0)), values, atol=1e-4)
    assert interpolate_voxels(values, torch.tensor([[[3.0, 0, 0]]])).item() == 0.0


def test_upright_box_recovers_a_rotated_box():
    rng = np.random.default_rng(0)
    local = rng.uniform(-0.5, 0.5, (400, 3)) * [0.2, 0.1, 0.3]
    yaw = 0.4
    r = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    centre, rot, ext = fit_slot_box(local @ r.T + [0.3, -0.1, 0.15], 1e-3)
    assert np.allclose(ext, [0.2, 0.1, 0.3], atol=0.01)
    assert np.allclose(centre, [0.3, -0.1, 0.15], atol=0.01)
    assert abs(abs(rot[:, 0] @ r[:, 0]) - 1) < 1e-3
