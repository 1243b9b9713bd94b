import torch

from real2sim.model.icsbp import ICSBP


def test_masks_sum_to_one_and_have_the_right_shapes():
    torch.manual_seed(0)
    sbp = ICSBP(feature_dim=8, num_slots=3).train()
    zeta, pts = torch.randn(2, 64, 8), torch.rand(2, 64, 3)
    out = sbp(zeta, pts, torch.Generator().manual_seed(1))
    assert out.masks.shape == (2, 5, 64)  # background, 3 objects, redundant scope
    assert torch.allclose(out.masks.sum(1), torch.ones(2, 64), atol=1e-5)
    assert (out.masks >= 0).all()
    assert out.seed_index.shape == (2, 3) and out.seed_points.shape == (2, 3, 3)
    assert torch.allclose(out.seed_points[0, 0], pts[0, out.seed_index[0, 0]])


def test_inference_seeds_are_deterministic_training_seeds_random():
    torch.manual_seed(0)
    sbp = ICSBP(feature_dim=4, num_slots=3)
    zeta, pts = torch.randn(1, 64, 4), torch.rand(1, 64, 3)
    sbp.eval()
    assert torch.equal(sbp(zeta, pts).seed_index, sbp(zeta, pts).seed_index)
    sbp.train()
    seeds = {tuple(sbp(zeta, pts, torch.Generator().manual_seed(s)).seed_index[0].tolist())
             for s in range(6)}
    assert len(seeds) > 1


def test_clusters_of_embeddings_get_separate_masks():
    sbp = ICSBP(feature_dim=2, num_slots=2, temperature=0.5).eval()
    with torch.no_grad():
        sbp.background_seed.copy_(torch.tensor([10.0, 10.0]))
    zeta = torch.cat([torch.zeros(1, 32, 2), torch.full((1, 32, 2), 3.0)], dim=1)
    out = sbp(zeta, torch.rand(1, 64, 3))
    hard = out.masks[0].argmax(0)
    assert len(set(hard[:32].tolist())) == 1 and len(set(hard[32:].tolist())) == 1
    assert hard[0] != hard[-1] and 0 not in hard.tolist()
