"""DreamUp3D training losses (paper section III-E) plus two optional extras.

Letters (STYLE.md): B batch, S object slots (S+1 components with the background), N input
points, N_q query samples (surface or free-space points, a count of their own),
V views, G^3 voxels per slot, h w the reduced depth maps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from real2sim.model.dreamup3d import DreamUp3D, ModelOutput
from real2sim.model.noise import NoiseSource, rand_rows, randint_rows
from real2sim.model.triplane import occupancy_from_sigma
from real2sim.train.config import TrainConfig

EPS = 1e-6


@dataclass
class LossBatch:
    """One batch on a device. points/colors (B, N, 3) input view; labels (B, N) int64 synth
    instance ids (0 table, k+1 objects, -1 unknown); surf_points/surf_colors (B, N_q, 3) surface
    samples from all views; empty_points (B, N_q, 3) uniform on the camera->surface segments and
    empty_weight (B, N_q) = 1/rho_empty normalised to mean 1; depth (B, V, h, w) metres (0 = no
    data); cam_from_table (B, V, 4, 4); intrinsics (B, V, 4) fx fy cx cy at depth resolution;
    sparsity_points (B, Ps, 3); plane_z (B,) RANSAC table height."""

    points: torch.Tensor
    colors: torch.Tensor
    labels: torch.Tensor
    surf_points: torch.Tensor
    surf_colors: torch.Tensor
    empty_points: torch.Tensor
    empty_weight: torch.Tensor
    depth: torch.Tensor
    cam_from_table: torch.Tensor
    intrinsics: torch.Tensor
    sparsity_points: torch.Tensor
    plane_z: torch.Tensor

    def to(self, device) -> "LossBatch":
        return LossBatch(**{k: v.to(device) for k, v in self.__dict__.items()})


def find_empty_voxels(voxels_table: torch.Tensor, depth: torch.Tensor,
                      cam_from_table: torch.Tensor, intrinsics: torch.Tensor,
                      margin_m: float) -> torch.Tensor:
    """(B, S, G^3) bool: voxel centre seen in front of the observed surface in any view.

    voxels_table (B, S, G^3, 3); depth (B, V, h, w) metres; cam_from_table (B, V, 4, 4);
    intrinsics (B, V, 4) fx fy cx cy.
    """
    b, s, g3, _ = voxels_table.shape
    v, h, w = depth.shape[1:]
    pts = voxels_table.reshape(b, 1, s * g3, 3)
    rot, trans = cam_from_table[:, :, :3, :3], cam_from_table[:, :, :3, 3]
    cam = torch.einsum("bvij,bupj->bvpi", rot, pts) + trans.unsqueeze(2)  # (B, V, N_q, 3)
    z = cam[..., 2].clamp(min=1e-6)
    fx, fy, cx, cy = (intrinsics[..., i:i + 1] for i in range(4))
    u = torch.round(cam[..., 0] / z * fx + cx).long()
    r = torch.round(cam[..., 1] / z * fy + cy).long()
    inside = (cam[..., 2] > 1e-3) & (u >= 0) & (u < w) & (r >= 0) & (r < h)
    flat = (r.clamp(0, h - 1) * w + u.clamp(0, w - 1))
    observed = depth.reshape(b, v, h * w).gather(2, flat)
    empty = inside & (observed > 0) & (cam[..., 2] < observed - margin_m)
    return empty.any(dim=1).view(b, s, g3)


def gaussian_log_likelihood(x: torch.Tensor, mean: torch.Tensor, std: float) -> torch.Tensor:
    """log N(x | mean, std^2 I) over the last (RGB) axis."""
    return (-0.5 * ((x - mean) / std) ** 2 - math.log(std * math.sqrt(2 * math.pi))).sum(-1)


def compute_obs_loss(model: DreamUp3D, out: ModelOutput, batch: LossBatch,
                     generator: NoiseSource) -> torch.Tensor:
    """L_obs = -log(phi_scene (sum_k N(x | c_k, s^2) phi_hat_k)^eta), eta ~ Ber(phi_scene)."""
    phi_scene, phi_hat, _, _, colour = model.render_points(out, batch.surf_points)
    loglik = gaussian_log_likelihood(batch.surf_colors.unsqueeze(1), colour,
                                     model.cfg.colour_std)  # (B, S+1, N_q)
    mix = torch.logsumexp(loglik + torch.log(phi_hat + EPS), dim=1)  # (B, N_q)
    u = rand_rows(tuple(phi_scene.shape), generator, phi_scene.device)  # (B, N_q)
    eta = (u < phi_scene.detach()).to(mix.dtype)
    return -(torch.log(phi_scene + EPS) + eta * mix).mean()


def compute_empty_loss(model: DreamUp3D, out: ModelOutput, batch: LossBatch,
                       margin_m: float) -> torch.Tensor:
    """L_empty = phi_0(p_empty)/rho_empty - sum_k log(1 - phi_k(p_e,k,obj))."""
    sigma, _ = model.query_scene(out, batch.empty_points)
    bg_term = (occupancy_from_sigma(sigma[:, 0]) * batch.empty_weight).mean()
    with torch.no_grad():
        empty = find_empty_voxels(out.object_voxel_table, batch.depth, batch.cam_from_table,
                                  batch.intrinsics, margin_m).to(out.object_voxel_phi.dtype)
    nll = -torch.log(1.0 - out.object_voxel_phi + EPS) * empty  # (B, S, G^3)
    obj_term = nll.mean(dim=2).sum(dim=1).mean()
    return bg_term + obj_term


def compute_shape_loss(out: ModelOutput) -> torch.Tensor:
    """L_shape = sum_k KL(Ber(T_tr(object-GRAF)) || Ber(shape-GRAF)) on the shape voxels."""
    t = out.distill_target.clamp(EPS, 1 - EPS)
    q = out.shape_phi.clamp(EPS, 1 - EPS)
    kl = t * torch.log(t / q) + (1 - t) * torch.log((1 - t) / (1 - q))
    return kl.mean(dim=2).sum(dim=1).mean()


def compute_att_loss(model: DreamUp3D, out: ModelOutput, batch: LossBatch) -> torch.Tensor:
    """L_att = sum_k (m_k - phi_hat_k(p))^2 + (m_scope - (1 - phi_scene(p)))^2 at the input points."""
    phi_scene, phi_hat, _, _, _ = model.render_points(out, batch.points)
    comp = ((out.masks[:, :-1] - phi_hat) ** 2).sum(dim=1)
    scope = (out.masks[:, -1] - (1.0 - phi_scene)) ** 2
    return (comp + scope).mean()


def compute_sparsity_loss(model: DreamUp3D, out: ModelOutput, batch: LossBatch) -> torch.Tensor:
    """PlenOctrees' Cauchy sparsity prior log(1 + 2 density^2) on uniform volume samples."""
    sigma, _ = model.query_scene(out, batch.sparsity_points)
    density = F.softplus(sigma).sum(dim=1)
    return torch.log1p(2.0 * density ** 2).mean()


def compute_mask_loss(out: ModelOutput, batch: LossBatch, pairs: int,
                      generator: NoiseSource) -> torch.Tensor:
    """Auxiliary (not in the paper): permutation-free mask supervision from synth labels.

    BCE of m_0 against "is table", plus BCE of the co-assignment sum_k m_k(i) m_k(j) over
    object slots against "same object" for random pairs of object points. Each is a mean
    over a scene's own valid points / pairs, then over the batch: every scene weighs the same
    and the value does not depend on which scenes share a batch (data-parallel ranks).
    """
    labels = batch.labels
    valid = labels >= 0
    is_bg = (labels == 0).to(out.masks.dtype)
    m0 = out.masks[:, 0].clamp(EPS, 1 - EPS)
    bg = scene_mean(F.binary_cross_entropy(m0, is_bg, reduction="none"), valid)
    b, n = labels.shape
    i = randint_rows(n, (b, pairs), generator, labels.device)
    j = randint_rows(n, (b, pairs), generator, labels.device)
    li, lj = labels.gather(1, i), labels.gather(1, j)
    use = (li > 0) & (lj > 0)
    obj = out.masks[:, 1:-1]  # (B, S, N)
    mi = obj.gather(2, i.unsqueeze(1).expand(-1, obj.shape[1], -1))
    mj = obj.gather(2, j.unsqueeze(1).expand(-1, obj.shape[1], -1))
    together = (mi * mj).sum(dim=1).clamp(EPS, 1 - EPS)  # (B, pairs)
    same = (li == lj).to(together.dtype)
    pair = scene_mean(F.binary_cross_entropy(together, same, reduction="none"), use)
    return bg + pair


def scene_mean(values: torch.Tensor, use: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of each scene's mean of values (B, M) where use (B, M) is true
    (a scene with none adds 0)."""
    use = use.to(values.dtype)
    return ((values * use).sum(1) / use.sum(1).clamp(min=1)).mean()


def compute_kl_loss(out: ModelOutput) -> torch.Tensor:
    """KL(N(mu, sigma^2) || N(0, I)) of the object latents, summed over L, mean over slots."""
    kl = 0.5 * (out.z_mu ** 2 + out.z_logvar.exp() - 1.0 - out.z_logvar).sum(-1)
    return kl.mean()


def compute_losses(model: DreamUp3D, out: ModelOutput, batch: LossBatch, cfg: TrainConfig,
                   generator: NoiseSource = None) -> dict[str, torch.Tensor]:
    """Every active term (weight > 0 for the optional ones) and their weighted sum 'total'."""
    w = cfg.losses
    terms = {
        "obs": compute_obs_loss(model, out, batch, generator),
        "empty": compute_empty_loss(model, out, batch, cfg.empty_margin_m),
        "shape": compute_shape_loss(out),
        "att": compute_att_loss(model, out, batch),
        "sparsity": compute_sparsity_loss(model, out, batch),
    }
    if w.mask > 0:
        terms["mask"] = compute_mask_loss(out, batch, cfg.mask_pairs, generator)
    if w.kl > 0:
        terms["kl"] = compute_kl_loss(out)
    terms["total"] = sum(getattr(w, k) * v for k, v in terms.items())
    return terms
