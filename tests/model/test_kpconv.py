import torch

from real2sim.model.kpconv import KPBlock, KPConv, make_kernel_points, upsample_nearest


def test_kernel_points_are_deterministic_and_inside_radius():
    a, b = make_kernel_points(15, 0.1), make_kernel_points(15, 0.1)
    assert a.shape == (15, 3)
    assert torch.equal(a, b)
    assert torch.allclose(a[0], torch.zeros(3))
    assert (a.norm(dim=1) <= 0.1 + 1e-6).all()


def test_kpconv_shapes():
    torch.manual_seed(0)
    conv = KPConv(5, 7, radius=0.2, num_kernel_points=5, num_neighbours=8)
    pts = torch.rand(2, 64, 3)
    out = conv(pts[:, :16], pts, torch.rand(2, 64, 5))
    assert out.shape == (2, 16, 7)


def test_kpconv_is_translation_invariant():
    torch.manual_seed(0)
    block = KPBlock(4, 8, radius=0.3, num_kernel_points=5, num_neighbours=8, stride=4)
    pts, feat = torch.rand(2, 64, 3), torch.rand(2, 64, 4)
    q1, out1 = block(pts, feat)
    shift = torch.tensor([3.0, -2.0, 0.5])
    q2, out2 = block(pts + shift, feat)
    assert q1.shape == (2, 16, 3) and out1.shape == (2, 16, 8)
    assert torch.allclose(q2, q1 + shift, atol=1e-5)
    assert torch.allclose(out1, out2, atol=1e-4)


def test_kpconv_depends_on_geometry():
    torch.manual_seed(0)
    conv = KPConv(1, 4, radius=0.3, num_kernel_points=5, num_neighbours=8)
    pts = torch.rand(1, 64, 3)
    feat = torch.ones(1, 64, 1)
    scaled = pts * torch.tensor([1.0, 1.0, 0.2])
    assert not torch.allclose(conv(pts, pts, feat), conv(scaled, scaled, feat), atol=1e-4)


def test_upsample_nearest_copies_the_closest_coarse_feature():
    fine = torch.tensor([[[0.0, 0, 0], [0.9, 0, 0], [0.2, 0, 0]]])
    coarse = torch.tensor([[[0.0, 0, 0], [1.0, 0, 0]]])
    feats = torch.tensor([[[1.0], [2.0]]])
    assert upsample_nearest(fine, coarse, feats).flatten().tolist() == [1.0, 2.0, 1.0]
