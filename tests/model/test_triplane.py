import torch

from real2sim.model.triplane import (PLANE_AXES, TriplaneGRAF, TriplaneGenerator,
                                     occupancy_from_sigma, sample_triplane)


def coordinate_planes(r: int) -> torch.Tensor:
    """(1, 3, 2, R, R): channel 0 holds the width coordinate, channel 1 the height one,
    both in [-1, 1] at pixel centres (align_corners=False)."""
    c = (torch.arange(r, dtype=torch.float32) + 0.5) / r * 2 - 1
    width = c.view(1, r).expand(r, r)  # varies along the last axis (W)
    height = c.view(r, 1).expand(r, r)  # varies along H
    plane = torch.stack([width, height])
    return plane.unsqueeze(0).unsqueeze(0).expand(1, 3, 2, r, r).clone()


def test_each_plane_reads_its_coordinate_pair():
    planes = coordinate_planes(8)
    torch.manual_seed(0)
    pts = torch.rand(1, 50, 3) * 1.5 - 0.75  # inside the outer half-pixel band
    feats = sample_triplane(planes, pts)  # (1, 3, P, 2)
    assert feats.shape == (1, 3, 50, 2)
    assert PLANE_AXES == ((0, 1), (0, 2), (1, 2))
    expected = {0: (0, 1), 1: (0, 2), 2: (1, 2)}  # xy, xz, yz
    for plane, (u, v) in expected.items():
        assert torch.allclose(feats[0, plane, :, 0], pts[0, :, u], atol=1e-5), plane
        assert torch.allclose(feats[0, plane, :, 1], pts[0, :, v], atol=1e-5), plane


def test_a_feature_on_one_plane_reacts_only_to_its_coordinates():
    planes = torch.zeros(1, 3, 1, 8, 8)
    planes[0, 1, 0] = coordinate_planes(8)[0, 1, 0]  # xz plane: value = x
    a = torch.tensor([[[0.3, -0.5, 0.1]]])
    b = torch.tensor([[[0.3, 0.6, 0.1]]])  # only y changes: xz plane must not notice
    fa, fb = sample_triplane(planes, a), sample_triplane(planes, b)
    assert torch.allclose(fa[0, 1], fb[0, 1])
    assert torch.allclose(fa[0, 1, 0, 0], torch.tensor(0.3), atol=1e-5)


def test_generator_and_graf_shapes():
    gen = TriplaneGenerator(latent_dim=8, channels=4, resolution=8)
    assert gen(torch.rand(3, 8)).shape == (3, 3, 4, 8, 8)
    graf = TriplaneGRAF(8, channels=4, resolution=8, hidden=8, with_colour=True)
    sigma, colour = graf(torch.rand(3, 8), torch.rand(3, 20, 3) * 2 - 1)
    assert sigma.shape == (3, 20) and colour.shape == (3, 20, 3)
    assert ((colour >= 0) & (colour <= 1)).all()
    shape_graf = TriplaneGRAF(8, channels=4, resolution=8, hidden=8, with_colour=False)
    assert shape_graf(torch.rand(3, 8), torch.rand(3, 20, 3))[1] is None


def test_queries_outside_the_cube_are_empty():
    graf = TriplaneGRAF(8, channels=4, resolution=8, hidden=8, with_colour=False)
    pts = torch.tensor([[[1.5, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    sigma, _ = graf(torch.rand(1, 8), pts)
    phi = occupancy_from_sigma(sigma)
    assert phi[0, 0] < 1e-4
    phi_any = occupancy_from_sigma(torch.randn(100) * 5)
    assert ((phi_any >= 0) & (phi_any <= 1)).all()
