"""The DreamUp3D network (paper section III): backbone -> IC-SBP -> shape completion and box
refit -> object / background encoders -> tri-plane GRAFs -> scene composition.

Letters (STYLE.md): B batch, N points (N_o: the top cfg.object_points of one slot's mask),
S object slots (S + 1 scene components: the background first), C channels, R tri-plane
resolution, G shape voxels per edge, L latent size.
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
from real2sim.model.noise import NoiseSource, randn_rows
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

    masks (B, S+2, N); seed_points (B, S, 3); slot_index (B, S, N_o) gathered point indices and
    slot_weight (B, S, N_o) their mask values; shape_boxes / object_boxes: the first (seed, b0)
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
        """Top-N_o points of each object mask: masks (B, S+2, N) -> indices (B, S, N_o) int64,
        weights (B, S, N_o) in [0, 1]."""
        obj = masks[:, 1:-1]  # (B, S, N): drop background and redundant scope
        n_o = min(self.cfg.object_points, obj.shape[-1])
        weight, index = obj.topk(n_o, dim=-1)
        return index, weight

    def encode_slots(self, encoder: nn.Module, points_table: torch.Tensor,
                     zeta_feat: torch.Tensor, index: torch.Tensor, weight: torch.Tensor,
                     boxes: SlotBoxes):
        """Run a canonical-frame encoder on every slot's gathered points.

        points_table: (B, N, 3) metres; zeta_feat: (B, N, C); index, weight: (B, S, N_o);
        boxes: SlotBoxes (B, S). Returns the encoder's output for the B*S point sets and the
        gathered points (B, S, N_o, 3) table-frame metres.
        """
        b, s, n_o = index.shape
        flat = index.reshape(b, s * n_o)
        pts = points_table.gather(1, flat.unsqueeze(-1).expand(-1, -1, 3)).view(b, s, n_o, 3)
        feat = zeta_feat.gather(1, flat.unsqueeze(-1).expand(-1, -1, zeta_feat.shape[-1]))
        feat = feat.view(b, s, n_o, -1) * weight.unsqueeze(-1)  # (B, S, N_o, C)
        can = canonicalise_points(pts, boxes)  # (B, S, N_o, 3)
        inputs = torch.cat([feat, weight.unsqueeze(-1), can[..., 2:3]], dim=-1)  # (.., C+2)
        out = encoder(can.reshape(b * s, n_o, 3), inputs.reshape(b * s, n_o, -1),
                      weight.reshape(b * s, n_o))
        return out, pts

    # ---- box refit (non-differentiable, as the paper's min-volume box) -----------------
    def refit_boxes(self, shape_boxes: SlotBoxes, shape_phi: torch.Tensor,
                    slot_points: torch.Tensor, slot_weight: torch.Tensor,
                    observed_fraction: float = 1.0, seed: int = 0) -> SlotBoxes:
        """Upright min-volume box over completion voxels (phi > phi_T) + observed points.

        shape_boxes: SlotBoxes (B, S); shape_phi: (B, S, G^3) in [0, 1]; slot_points:
        (B, S, N_o, 3) table-frame metres; slot_weight: (B, S, N_o) in [0, 1] (> 0.5 counts
        as observed). Returns the refit SlotBoxes (B, S).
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
            for slot in range(s):
                obs = pts_np[i, slot][obs_np[i, slot]]
                if observed_fraction < 1.0 and len(obs):
                    keep = max(1, int(round(observed_fraction * len(obs))))
                    obs = obs[rng.choice(len(obs), keep, replace=False)]
                pts = np.concatenate([obs, vox_np[i, slot][occ_np[i, slot]]])
                if len(pts) < 4:  # empty slot: keep the seed frame
                    centers[i, slot], rots[i, slot] = seeds[i, slot], np.eye(3)
                    exts[i, slot] = cfg.initial_box_m
                    continue
                centers[i, slot], rots[i, slot], exts[i, slot] = fit_slot_box(pts, cfg.min_box_m)
        dev, dt = shape_phi.device, torch.float32
        extents = torch.as_tensor(exts, device=dev, dtype=dt)
        size = (extents.max(-1).values * cfg.box_margin).clamp(cfg.min_box_m, cfg.initial_box_m)
        return SlotBoxes(torch.as_tensor(centers, device=dev, dtype=dt),
                         torch.as_tensor(rots, device=dev, dtype=dt), size, extents)

    # ---- forward: one method per step ------------------------------------------------
    def forward(self, points_table: torch.Tensor, colors: torch.Tensor,
                generator: NoiseSource = None,
                masks_override: torch.Tensor | None = None,
                boxes_override: SlotBoxes | None = None,
                plane_z: torch.Tensor | None = None,
                observed_fraction: float = 1.0) -> ModelOutput:
        """The whole network on a batch of scenes.

        points_table: (B, N, 3) float, table frame, metres (table z = 0).
        colors: (B, N, 3) float RGB in [0, 1].
        masks_override: (B, S+2, N) float, replaces the IC-SBP masks; boxes_override: SlotBoxes
            (B, S), replaces the refit boxes (the "shape completion only" use with an external
            segmentation and poses).
        plane_z: (B,) float, the detected table height in metres (default 0: the table frame's
            table). observed_fraction in (0, 1]: see refit_boxes.
        """
        zeta_seg, zeta_feat = self.backbone(points_table, colors)  # (B, N, C) each
        slots = self.icsbp(zeta_seg, points_table, generator)
        masks = slots.masks if masks_override is None else masks_override  # (B, S+2, N)
        index, weight = self.gather_slots(masks)  # (B, S, N_o) each
        seed_points = (slots.seed_points if masks_override is None
                       else self.mask_centroids(points_table, index, weight))
        shape_boxes = self.initial_boxes(seed_points)
        shape_phi, slot_points = self.complete_shapes(points_table, zeta_feat, index, weight,
                                                      shape_boxes)
        object_boxes = boxes_override or self.refit_boxes(shape_boxes, shape_phi, slot_points,
                                                          weight, observed_fraction)
        z_mu, z_logvar, object_planes = self.encode_objects(points_table, zeta_feat, index,
                                                            weight, object_boxes, generator)
        object_voxel_phi, object_voxel_table, distill = self.object_voxels(
            object_planes, shape_boxes, object_boxes)
        b = points_table.shape[0]
        return ModelOutput(
            masks=masks, seed_points=seed_points, slot_index=index, slot_weight=weight,
            shape_boxes=shape_boxes, object_boxes=object_boxes, shape_phi=shape_phi,
            object_voxel_table=object_voxel_table, object_voxel_phi=object_voxel_phi,
            distill_target=distill, z_mu=z_mu, z_logvar=z_logvar, object_planes=object_planes,
            background_planes=self.encode_background(points_table, zeta_feat, masks[:, 0]),
            plane_z=torch.zeros(b, device=points_table.device) if plane_z is None else plane_z)

    def mask_centroids(self, points_table: torch.Tensor, index: torch.Tensor,
                       weight: torch.Tensor) -> torch.Tensor:
        """Seed T_k of given masks: the weighted centroid of each slot's gathered points.

        points_table: (B, N, 3) metres; index, weight: (B, S, N_o) from gather_slots.
        Returns (B, S, 3) table-frame metres.
        """
        b, s, _ = index.shape
        pts = points_table.gather(1, index.reshape(b, -1, 1).expand(-1, -1, 3))  # (B, S*N_o, 3)
        pts = pts.view(b, s, -1, 3)  # (B, S, N_o, 3)
        return (pts * weight.unsqueeze(-1)).sum(2) / weight.sum(2, keepdim=True).clamp(min=1e-6)

    def initial_boxes(self, seed_points: torch.Tensor) -> SlotBoxes:
        """The first canonical frames b0: axis-aligned cubes of edge cfg.initial_box_m at the
        seeds. seed_points: (B, S, 3) table-frame metres."""
        b, s, _ = seed_points.shape
        eye = torch.eye(3, device=seed_points.device).expand(b, s, 3, 3)
        size0 = torch.full((b, s), self.cfg.initial_box_m, device=seed_points.device)
        return SlotBoxes(seed_points, eye, size0, size0.unsqueeze(-1).expand(-1, -1, 3))

    def complete_shapes(self, points_table: torch.Tensor, zeta_feat: torch.Tensor,
                        index: torch.Tensor, weight: torch.Tensor, shape_boxes: SlotBoxes
                        ) -> tuple[torch.Tensor, torch.Tensor]:
        """Shape completion: shape-GRAF occupancy on the G^3 voxels of each initial box.

        points_table: (B, N, 3); zeta_feat: (B, N, C); index, weight: (B, S, N_o).
        Returns shape_phi (B, S, G^3) in [0, 1] and the gathered slot points (B, S, N_o, 3).
        """
        b, s, _ = index.shape
        e_k, slot_points = self.encode_slots(self.shape_encoder, points_table, zeta_feat,
                                             index, weight, shape_boxes)
        vox = self.voxels_can.unsqueeze(0).expand(b * s, -1, -1)  # (B*S, G^3, 3)
        shape_sigma, _ = self.shape_graf(e_k, vox)  # (B*S, G^3)
        return occupancy_from_sigma(shape_sigma).view(b, s, -1), slot_points

    def encode_objects(self, points_table: torch.Tensor, zeta_feat: torch.Tensor,
                       index: torch.Tensor, weight: torch.Tensor, object_boxes: SlotBoxes,
                       generator: NoiseSource
                       ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Object encoder in the refit frames -> z_k -> object-GRAF tri-planes (z sampled
        with `generator` when training, z = mu otherwise).

        Returns z_mu, z_logvar (B, S, L) and object_planes (B*S, 3, C, R, R).
        """
        b, s, _ = index.shape
        (z_mu, z_logvar), _ = self.encode_slots(self.object_encoder, points_table, zeta_feat,
                                                index, weight, object_boxes)  # (B*S, L) each
        z = z_mu
        if self.training:
            noise = randn_rows(tuple(z_mu.shape), generator, z_mu.device)  # (B*S, L)
            z = z_mu + noise * torch.exp(0.5 * z_logvar)
        return z_mu.view(b, s, -1), z_logvar.view(b, s, -1), self.object_graf.make_planes(z)

    def object_voxels(self, object_planes: torch.Tensor, shape_boxes: SlotBoxes,
                      object_boxes: SlotBoxes
                      ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The object-GRAF on its own box voxels and the self-distillation teacher.

        object_planes: (B*S, 3, C, R, R). Returns object_voxel_phi (B, S, G^3), the voxel
        centres object_voxel_table (B, S, G^3, 3) metres, and distill_target (B, S, G^3):
        T_tr of the detached object_voxel_phi read at the shape voxels.
        """
        b, s = object_boxes.size.shape
        vox = self.voxels_can.unsqueeze(0).expand(b * s, -1, -1)  # (B*S, G^3, 3)
        obj_sigma, _ = self.object_graf.query(object_planes, vox)  # (B*S, G^3)
        object_voxel_phi = occupancy_from_sigma(obj_sigma).view(b, s, -1)
        vox_slots = self.voxels_can.expand(b, s, -1, -1)  # (B, S, G^3, 3)
        object_voxel_table = decanonicalise_points(vox_slots, object_boxes)
        shape_vox_table = decanonicalise_points(vox_slots, shape_boxes)  # (B, S, G^3, 3)
        in_obj = canonicalise_points(shape_vox_table, object_boxes).reshape(b * s, -1, 3)
        distill = interpolate_voxels(object_voxel_phi.detach().reshape(b * s, -1), in_obj)
        return object_voxel_phi, object_voxel_table, distill.view(b, s, -1)

    def encode_background(self, points_table: torch.Tensor, zeta_feat: torch.Tensor,
                          background_mask: torch.Tensor) -> torch.Tensor:
        """Background encoder over all points weighted by m_0 -> background tri-planes.

        points_table: (B, N, 3); zeta_feat: (B, N, C); background_mask: (B, N) in [0, 1].
        Returns (B, 3, C, R, R).
        """
        bg_can = self.background_canonical(points_table)  # (B, N, 3)
        bg_w = background_mask.unsqueeze(-1)  # (B, N, 1)
        bg_in = torch.cat([zeta_feat * bg_w, bg_w, bg_can[..., 2:3]], dim=-1)  # (B, N, C+2)
        z_bg = self.background_encoder(bg_can, bg_in, background_mask)  # (B, L)
        return self.background_graf.make_planes(z_bg)

    def background_canonical(self, points_table: torch.Tensor) -> torch.Tensor:
        """Table-frame metres -> the background GRAF's cube: x, y, z divided by the half extent."""
        return points_table / self.cfg.scene_half_extent_m

    def query_scene(self, out: ModelOutput, points_table: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor]:
        """sigma (B, S+1, N) and colour (B, S+1, N, 3) of every component at (B, N, 3)
        table-frame points (metres); component 0 is the background, restricted to the table
        slab z <= plane_z + cfg.background_slab_m."""
        b, n, _ = points_table.shape
        s = out.object_boxes.center.shape[1]
        bg_sigma, bg_col = self.background_graf.query(out.background_planes,
                                                      self.background_canonical(points_table))
        # (B, N) and (B, N, 3)
        below = points_table[..., 2] <= out.plane_z.unsqueeze(1) + self.cfg.background_slab_m
        bg_sigma = torch.where(below, bg_sigma,
                               torch.full_like(bg_sigma, TriplaneGRAF.OUTSIDE_SIGMA))
        can = canonicalise_points(points_table.unsqueeze(1).expand(-1, s, -1, -1),
                                  out.object_boxes)
        obj_sigma, obj_col = self.object_graf.query(out.object_planes, can.reshape(b * s, n, 3))
        # obj_sigma (B*S, N), obj_col (B*S, N, 3) -> components (B, S+1, N[, 3])
        sigma = torch.cat([bg_sigma.unsqueeze(1), obj_sigma.view(b, s, n)], dim=1)
        colour = torch.cat([bg_col.unsqueeze(1), obj_col.view(b, s, n, 3)], dim=1)
        return sigma, colour

    def render_points(self, out: ModelOutput, points_table: torch.Tensor):
        """points_table (B, N, 3) metres -> phi_scene (B, N), phi_hat (B, S+1, N),
        colour_scene (B, N, 3), sigma (B, S+1, N), colour (B, S+1, N, 3)."""
        sigma, colour = self.query_scene(out, points_table)
        phi_scene, phi_hat, colour_scene = compose_scene(sigma, colour)
        return phi_scene, phi_hat, colour_scene, sigma, colour
