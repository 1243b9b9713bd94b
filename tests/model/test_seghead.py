"""Segmentation head (model/seghead.py): shapes, the discriminative loss, a short overfit."""
import numpy as np
import torch

from real2sim.model.seghead import (DELTA_PULL, SegmentationHead, discriminative_loss,
                                    tiny_seghead_config)
from real2sim.model.segment_learned import LearnedEdgeCue, predict_points
from real2sim.model.weights import save_weights
from real2sim.train.segmentation import SegTrainConfig, seg_losses


def two_boxes(n: int = 64, seed: int = 0) -> dict[str, torch.Tensor]:
    """Points of two touching 6 cm boxes of one colour (labels 1, 2) and table ripple (0)."""
    g = torch.Generator().manual_seed(seed)
    pts = torch.rand(n, 3, generator=g) * torch.tensor([0.12, 0.06, 0.06])
    labels = torch.where(pts[:, 0] < 0.06, 1, 2)
    labels[: n // 8] = 0
    pts[: n // 8, 2] = 0.004
    normals = torch.zeros(n, 3)
    normals[:, 2] = 1.0
    return {"points": pts, "colors": torch.full((n, 3), 0.5), "normals": normals,
            "labels": labels}


def test_head_output_shapes():
    cfg = tiny_seghead_config()
    model = SegmentationHead(cfg)
    b = two_boxes(cfg.num_points)
    emb, fg = model(b["points"][None].repeat(2, 1, 1), b["colors"][None].repeat(2, 1, 1),
                    b["normals"][None].repeat(2, 1, 1))
    assert emb.shape == (2, cfg.num_points, cfg.embedding_dim)
    assert fg.shape == (2, cfg.num_points)


def test_discriminative_loss_is_zero_for_separated_tight_clusters():
    labels = torch.tensor([0, 1, 1, 2, 2])
    emb = torch.tensor([[9.0, 9], [0, 0], [0, DELTA_PULL / 2], [5, 0], [5, 0.1]])
    pull, push = discriminative_loss(emb, labels)
    assert float(pull) == 0.0 and float(push) == 0.0
    pull, push = discriminative_loss(torch.zeros(5, 2), labels)
    assert float(push) > 0


def test_short_overfit_lowers_the_loss():
    torch.manual_seed(0)
    cfg = SegTrainConfig(model=tiny_seghead_config())
    model = SegmentationHead(cfg.model)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    batch = [two_boxes(cfg.model.num_points)]
    first = float(seg_losses(model, batch, cfg)["total"].detach())
    for _ in range(40):
        opt.zero_grad()
        seg_losses(model, batch, cfg)["total"].backward()
        opt.step()
    assert float(seg_losses(model, batch, cfg)["total"].detach()) < 0.6 * first


def test_learned_cue_reads_a_checkpoint(tmp_path):
    cfg = tiny_seghead_config()
    path = save_weights(tmp_path / "seg.pt", SegmentationHead(cfg), 1,
                        '{"model": {"num_points": 64, "embedding_dim": 4, '
                        '"backbone_channels": [8, 16], "backbone_radii_m": [0.05, 0.1], '
                        '"neighbours": 8, "kernel_points": 5}}')
    b = {k: v.numpy() for k, v in two_boxes(100).items()}
    emb, fg = predict_points(LearnedEdgeCue(path, "fused").model, b["points"], b["colors"],
                             b["normals"], seed=0)
    assert emb.shape == (100, 4) and fg.shape == (100,)
    edges = np.array([[0, 1], [2, 3]])
    keep, creases = LearnedEdgeCue(path, "learned")(b["points"], b["colors"], b["normals"],
                                                    edges, np.ones(2, bool),
                                                    np.zeros(2, bool), 0.012)
    assert keep.shape == (2,) and creases is False
