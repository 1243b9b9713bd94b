"""The DreamUp3D network (paper section III): backbone -> IC-SBP -> shape completion and box
refit -> object / background encoders -> tri-plane GRAFs -> scene composition.

Letters: B batch, N input points, S object slots, K = S + 1 components (background first),
P query points, G shape voxels per edge, L latent size.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from real2sim.model.backbone import Backbone
from real2sim.model.compose import (SlotBoxes, canonicalise_points, compose_scene,
                                    decanonicalise_points, interpolate_voxels,
                                    make_voxel_centres)
from real2sim.model.config import DreamUp3DConfig
from real2sim.model.encoders import (GaussianEncoder, PointSetEncoder, encoder_in_channels)
from real2sim.model.icsbp import ICSBP
from real2sim.model.triplane import TriplaneGRAF, occupancy_from_sigma
from real2sim.perception.boxes import fit_min_volume_box


def fit_slot_box(points_table: np.ndarray, min_extent_m: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Upright min-volume box (center (3,), table_from_box (3, 3), extents (3,)) of one slot's
    (N, 3) table-frame points, N >= 1: perception's fitter (bottom on the table, as objects
    rest on it), every extent at least min_extent_m."""
    box = fit_min_volume_box(points_table, upright=True)
    return box.center, box.rotation, np.maximum(box.extents, min_extent_m)


@dataclass
class ModelOutput:
    """Everything the losses and the inference backend need from one forward pass.

    masks (B, S+2, N); seed_points (B, S, 3); slot_index (B, S, Po) gathered point indices and
    slot_weight (B, S, Po) their mask values; shape_boxes / object_boxes: the first (seed, b0)
    and the refit canonical frames; shape_phi (B, S, G^3) shape-GRAF occupancy on the shape
    voxels; object_voxel_table (B, S, G^3, 3) and object_voxel_phi (B, S, G^3) the object-GRAF
    on its own box voxels; distill_target (B, S, G^3) T_tr of object_voxel_phi at the shape
    voxels (detached teacher); z_mu / z_logvar (B, S, L); object_planes (B*S, 3, C, R, R);
    background_planes (B, 3, C, R, R).
    """

    masks: torch.Tensor
    seed_points: torch.Tensor
    slot_index: torch.Tensor
    slot_weight: torch.Tensor
    shape_boxes: SlotBoxes
    object_boxes: SlotBoxes
    shape_phi: torch.Tensor
    object_voxel_table: torch.Tensor
    object_voxel_phi: torch.Tensor
    distill_target: torch.Tensor
    z_mu: torch.Tensor
    z_logvar: torch.Tensor
    object_planes: torch.Tensor
    background_planes: torch.Tensor
    plane_z: torch.Tensor  # (B,) height of the RANSAC table plane in the table frame, metres


class DreamUp3D(nn.Module):
    def __init__(self, cfg: DreamUp3DConfig):
        super().__init__()
        self.cfg = cfg
        self.backbone = Backbone(cfg)
        self.icsbp = ICSBP(cfg.feature_dim, cfg.num_slots, cfg.icsbp_temperature)
        cin = encoder_in_channels(cfg)
        self.shape_encoder = PointSetEncoder(cfg, cin, cfg.latent_dim)
        self.object_encoder = GaussianEncoder(cfg, cin)
        self.background_encoder = PointSetEncoder(cfg, cin, cfg.latent_dim)
        graf = dict(channels=cfg.triplane_channels, resolution=cfg.triplane_res,
                    hidden=cfg.decoder_hidden)
        self.shape_graf = TriplaneGRAF(cfg.latent_dim, with_colour=False, **graf)
        self.object_graf = TriplaneGRAF(cfg.latent_dim, with_colour=True, **graf)
        self.background_graf = TriplaneGRAF(cfg.latent_dim, with_colour=True, **graf)
        for graf_module in (self.shape_graf, self.object_graf):
            # start nearly empty so the first box refits follow the observed points only
            nn.init.constant_(graf_module.mlp[-1].bias[:1], -2.0)
        self.register_buffer("voxels_can", make_voxel_centres(cfg.shape_voxels), persistent=False)

    # ---- slot point sets ---------------------------------------------------------------
    def gather_slots(self, masks: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Top-Po points of each object mask: indices (B, S, Po), weights (B, S, Po)."""
        obj = masks[:, 1:-1]  # (B, S, N): drop background and redundant scope
        po = min(self.cfg.object_points, obj.shape[-1])
        weight, index = obj.topk(po, dim=-1)
        return index, weight

    def encode_slots(self, encoder: nn.Module, points_table: torch.Tensor,
                     zeta_feat: torch.Tensor, index: torch.Tensor, weight: torch.Tensor,
                     boxes: SlotBoxes):
        """Run a canonical-frame encoder on every slot's gathered points."""
        b, s, po = index.shape
        flat = index.reshape(b, s * po)
        pts = points_table.gather(1, flat.unsqueeze(-1).expand(-1, -1, 3)).view(b, s, po, 3)
        feat = zeta_feat.gather(1, flat.unsqueeze(-1).expand(-1, -1, zeta_feat.shape[-1]))
        feat = feat.view(b, s, po, -1) * weight.unsqueeze(-1)
        can = canonicalise_points(pts, boxes)  # (B, S, Po, 3)
        inputs = torch.cat([feat, weight.unsqueeze(-1), can[..., 2:3]], dim=-1)
        out = encoder(can.reshape(b * s, po, 3), inputs.reshape(b * s, po, -1),
                      weight.reshape(b * s, po))
        return out, pts

    # ---- box refit (non-differentiable, as the paper's min-volume box) -----------------
    def refit_boxes(self, shape_boxes: SlotBoxes, shape_phi: torch.Tensor,
                    slot_points: torch.Tensor, slot_weight: torch.Tensor,
                    observed_fraction: float = 1.0, seed: int = 0) -> SlotBoxes:
        """Upright min-volume box over completion voxels (phi > phi_T) + observed points.

        observed_fraction < 1 keeps only that random share of each slot's observed points
        (the paper's Table III: fewer observed outliers, the completion carries the shape).
        """
        cfg = self.cfg
        rng = np.random.default_rng(seed)
        b, s = shape_phi.shape[:2]
        vox_table = decanonicalise_points(self.voxels_can.expand(b, s, -1, -1), shape_boxes)
        # .float(): numpy has no bfloat16 (CUDA autocast)
        vox_np = vox_table.detach().float().cpu().numpy()
        occ_np = (shape_phi > cfg.occupancy_threshold).detach().cpu().numpy()
        pts_np = slot_points.detach().float().cpu().numpy()
        obs_np = (slot_weight > 0.5).detach().cpu().numpy()
        centers, rots, exts = np.zeros((b, s, 3)), np.zeros((b, s, 3, 3)), np.zeros((b, s, 3))
        seeds = shape_boxes.center.detach().float().cpu().numpy()
        for i in range(b):
            for k in range(s):
                obs = pts_np[i, k][obs_np[i, k]]
                if observed_fraction < 1.0 and len(obs):
                    keep = max(1, int(round(observed_fraction * len(obs))))
                    obs = obs[rng.choice(len(obs), keep, replace=False)]
                pts = np.concatenate([obs, vox_np[i, k][occ_np[i, k]]])
                if len(pts) < 4:  # empty slot: keep the seed frame
                    centers[i, k], rots[i, k] = seeds[i, k], np.eye(3)
                    exts[i, k] = cfg.initial_box_m
                    continue
                centers[i, k], rots[i, k], exts[i, k] = fit_slot_box(pts, cfg.min_box_m)
        dev, dt = shape_phi.device, torch.float32
        extents = torch.as_tensor(exts, device=dev, dtype=dt)
        size = (extents.max(-1).values * cfg.box_margin).clamp(cfg.min_box_m, cfg.initial_box_m)
        return SlotBoxes(torch.as_tensor(centers, device=dev, dtype=dt),
                         torch.as_tensor(rots, device=dev, dtype=dt), size, extents)

    # ---- forward ---------------------------------------------------------------------
    def forward(self, points_table: torch.Tensor, colors: torch.Tensor,
                generator: torch.Generator | None = None,
                masks_override: torch.Tensor | None = None,
                boxes_override: SlotBoxes | None = None,
                plane_z: torch.Tensor | None = None,
                observed_fraction: float = 1.0) -> ModelOutput:
        """points_table (B, N, 3) metres, table z = 0; colors (B, N, 3) in [0, 1].

        masks_override (B, S+2, N) replaces the IC-SBP masks and boxes_override the refit
        boxes (the "shape completion only" use with an external segmentation and poses).
        plane_z (B,) is the detected table height (default 0: the table frame's table).
        """
        cfg = self.cfg
        b = points_table.shape[0]
        zeta_seg, zeta_feat = self.backbone(points_table, colors)
        slots = self.icsbp(zeta_seg, points_table, generator)
        masks = slots.masks if masks_override is None else masks_override
        index, weight = self.gather_slots(masks)
        s = index.shape[1]
        seed_points = slots.seed_points
        if masks_override is not None:  # seed = the weighted centroid of each given mask
            pts_g = points_table.gather(1, index.reshape(b, -1, 1).expand(-1, -1, 3))
            pts_g = pts_g.view(b, s, -1, 3)
            seed_points = (pts_g * weight.unsqueeze(-1)).sum(2) / weight.sum(2, keepdim=True
                                                                             ).clamp(min=1e-6)
        eye = torch.eye(3, device=points_table.device).expand(b, s, 3, 3)
        size0 = torch.full((b, s), cfg.initial_box_m, device=points_table.device)
        shape_boxes = SlotBoxes(seed_points, eye, size0, size0.unsqueeze(-1).expand(-1, -1, 3))

        # shape completion: shape-GRAF occupancy on the G^3 voxels of the initial box
        e_k, slot_points = self.encode_slots(self.shape_encoder, points_table, zeta_feat,
                                             index, weight, shape_boxes)
        vox = self.voxels_can.unsqueeze(0).expand(b * s, -1, -1)
        shape_sigma, _ = self.shape_graf(e_k, vox)
        shape_phi = occupancy_from_sigma(shape_sigma).view(b, s, -1)
        object_boxes = boxes_override or self.refit_boxes(shape_boxes, shape_phi, slot_points,
                                                          weight, observed_fraction)

        # object encoder in the refit frame -> z_k -> object-GRAF tri-planes
        z_out, _ = self.encode_slots(self.object_encoder, points_table, zeta_feat, index,
                                     weight, object_boxes)
        z_mu, z_logvar = z_out
        z = z_mu
        if self.training:
            noise = torch.randn(z_mu.shape, generator=generator, device=z_mu.device)
            z = z_mu + noise * torch.exp(0.5 * z_logvar)
        object_planes = self.object_graf.make_planes(z)
        obj_sigma, _ = self.object_graf.query(object_planes, vox)
        object_voxel_phi = occupancy_from_sigma(obj_sigma).view(b, s, -1)
        object_voxel_table = decanonicalise_points(self.voxels_can.expand(b, s, -1, -1),
                                                   object_boxes)
        # self-distillation teacher: object-GRAF voxels read at the shape voxels
        shape_vox_table = decanonicalise_points(self.voxels_can.expand(b, s, -1, -1),
                                                shape_boxes)
        in_obj = canonicalise_points(shape_vox_table, object_boxes).reshape(b * s, -1, 3)
        distill = interpolate_voxels(object_voxel_phi.detach().reshape(b * s, -1), in_obj)

        # background encoder over all points, masked by m_0
        bg_w = masks[:, 0]
        bg_can = self.background_canonical(points_table)
        bg_in = torch.cat([zeta_feat * bg_w.unsqueeze(-1), bg_w.unsqueeze(-1),
                           bg_can[..., 2:3]], dim=-1)
        z_bg = self.background_encoder(bg_can, bg_in, bg_w)
        background_planes = self.background_graf.make_planes(z_bg)
        return ModelOutput(masks, seed_points, index, weight, shape_boxes, object_boxes,
                           shape_phi, object_voxel_table, object_voxel_phi,
                           distill.view(b, s, -1), z_mu.view(b, s, -1), z_logvar.view(b, s, -1),
                           object_planes, background_planes,
                           torch.zeros(b, device=points_table.device) if plane_z is None
                           else plane_z)

    def background_canonical(self, points_table: torch.Tensor) -> torch.Tensor:
        """Table-frame metres -> the background GRAF's cube: x, y, z divided by the half extent."""
        return points_table / self.cfg.scene_half_extent_m

    def query_scene(self, out: ModelOutput, points_table: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor]:
        """sigma (B, K, P) and colour (B, K, P, 3) of every component at (B, P, 3) table-frame
        points; component 0 is the background, restricted to the table slab z <= slab."""
        b, p, _ = points_table.shape
        s = out.object_boxes.center.shape[1]
        bg_sigma, bg_col = self.background_graf.query(out.background_planes,
                                                      self.background_canonical(points_table))
        below = points_table[..., 2] <= out.plane_z.unsqueeze(1) + self.cfg.background_slab_m
        bg_sigma = torch.where(below, bg_sigma,
                               torch.full_like(bg_sigma, TriplaneGRAF.OUTSIDE_SIGMA))
        can = canonicalise_points(points_table.unsqueeze(1).expand(-1, s, -1, -1),
                                  out.object_boxes)
        obj_sigma, obj_col = self.object_graf.query(out.object_planes, can.reshape(b * s, p, 3))
        sigma = torch.cat([bg_sigma.unsqueeze(1), obj_sigma.view(b, s, p)], dim=1)
        colour = torch.cat([bg_col.unsqueeze(1), obj_col.view(b, s, p, 3)], dim=1)
        return sigma, colour

    def render_points(self, out: ModelOutput, points_table: torch.Tensor):
        """phi_scene (B, P), phi_hat (B, K, P), colour_scene (B, P, 3), sigma, colour."""
        sigma, colour = self.query_scene(out, points_table)
        phi_scene, phi_hat, colour_scene = compose_scene(sigma, colour)
        return phi_scene, phi_hat, colour_scene, sigma, colour
