import torch

from real2sim.model.dreamup3d import DreamUp3D
from real2sim.train.data import SceneSamples, build_cache, collate_batch
from real2sim.train.losses import compute_losses, find_empty_voxels

PAPER_TERMS = ("obs", "empty", "shape", "att", "sparsity")


def test_empty_voxels_are_those_in_front_of_the_surface():
    # camera at the origin looking along +z (cam = table), a wall at z = 1 m
    depth = torch.ones(1, 1, 4, 4)
    cam = torch.eye(4).view(1, 1, 4, 4)
    intr = torch.tensor([[[4.0, 4.0, 1.5, 1.5]]])
    vox = torch.tensor([[[[0.0, 0.0, 0.5], [0.0, 0.0, 1.5], [0.0, 0.0, 0.995],
                          [5.0, 0.0, 0.5]]]])  # in front, behind, within margin, off-image
    empty = find_empty_voxels(vox, depth, cam, intr, margin_m=0.01)
    assert empty.tolist() == [[[True, False, False, False]]]


def make_batch(tiny_data, tiny_cfg, tmp_path):
    ds = SceneSamples(build_cache(tiny_data, tiny_cfg, tmp_path / "cache"), tiny_cfg)
    return collate_batch([ds[0]])


def test_losses_are_finite_scalars(tiny_data, tiny_cfg, tmp_path):
    torch.manual_seed(0)
    model = DreamUp3D(tiny_cfg.model)
    batch = make_batch(tiny_data, tiny_cfg, tmp_path)
    out = model(batch.points, batch.colors, generator=torch.Generator().manual_seed(0))
    terms = compute_losses(model, out, batch, tiny_cfg, torch.Generator().manual_seed(0))
    assert set(PAPER_TERMS) | {"mask", "total"} == set(terms)
    for name, value in terms.items():
        assert value.dim() == 0 and torch.isfinite(value), name


def test_overfitting_one_scene_lowers_every_loss_term(tiny_data, tiny_cfg, tmp_path):
    """Each term alone is optimised on one fixed tiny scene and must drop; the weighted
    total of all terms must drop too (terms trade off against each other, so jointly not
    every one needs to fall)."""
    batch = make_batch(tiny_data, tiny_cfg, tmp_path)

    def losses(model):
        g = torch.Generator().manual_seed(3)  # same seeds each step: a fixed objective
        out = model(batch.points, batch.colors, generator=g)
        return compute_losses(model, out, batch, tiny_cfg, g)

    for name in PAPER_TERMS + ("mask", "total"):
        torch.manual_seed(0)
        model = DreamUp3D(tiny_cfg.model).train()
        if name == "shape":  # give the distillation teacher something to teach
            torch.nn.init.constant_(model.object_graf.mlp[-1].bias[:1], 1.0)
        opt = torch.optim.Adam(model.parameters(), lr=3e-3)
        first = float(losses(model)[name])
        for _ in range(25):
            loss = losses(model)[name]
            opt.zero_grad()
            loss.backward()
            opt.step()
        last = float(losses(model)[name])
        assert last < first, f"{name}: {first:.4f} -> {last:.4f}"
