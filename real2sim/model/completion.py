"""Per-object DreamUp3D shape completion conditioned on the geometric carving (issue 12).

One object at a time (after segmentation): its own observed points (N of its pixels, table
frame) and the carved occupancy of perception.completion resampled into its canonical cube.
Paper steps kept: shape encoder -> e_k -> shape-GRAF (tri-plane) on G^3 voxels -> upright
min-volume box refit over the completion voxels (phi > phi_T) plus the observed points ->
object encoder in the refit frame -> z_k -> object-GRAF; L_shape distils the object-GRAF into
the shape-GRAF. Added: each GRAF reads the carving as extra tri-plane channels (mean and max
projections along each plane's normal) and as a per-query value c(p), and predicts a residual
on the carving's own logit, sigma(p) = prior(c(p)) + r(p), with r's last layer zero at
initialisation, so an untrained net reproduces the carving exactly (phi > 0.5 iff c > 0.5).

Letters (STYLE.md): B objects, N points, G shape voxels per edge, G_c carved-grid cells per
edge, C channels, R tri-plane resolution, L latent size, Q query points.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from real2sim.model.backbone import make_mlp
from real2sim.model.completion_config import (BOX_FEATURES, INITIAL_LOGVAR, INPUT_FEATURES,
                                              SIGMA_HALF, CompletionConfig)
from real2sim.model.compose import (SlotBoxes, canonicalise_points, decanonicalise_points,
                                    interpolate_voxels, make_voxel_centres)
from real2sim.model.encoders import GaussianEncoder, PointSetEncoder
from real2sim.model.noise import NoiseSource, randn_rows
from real2sim.model.triplane import PLANE_AXES, TriplaneGenerator, sample_triplane
from real2sim.model.triplane import occupancy_from_sigma
from real2sim.perception.boxes import fit_min_volume_box

class CarvePlanes(nn.Module):
    """Carved grid (B, G_c^3), C order (x slowest) -> tri-plane channels (B, 3, C_c, R, R).

    Plane i is laid out as (height, width) = (PLANE_AXES[i][1], PLANE_AXES[i][0]), the layout
    sample_triplane reads, from the mean and the max of the carving along the plane's normal.
    """

    def __init__(self, channels: int, resolution: int):
        super().__init__()
        self.resolution = resolution
        self.convs = nn.ModuleList(
            nn.Sequential(nn.Conv2d(2, channels, 3, padding=1), nn.LeakyReLU(0.1),
                          nn.Conv2d(channels, channels, 3, padding=1)) for _ in PLANE_AXES)

    @staticmethod
    def project(carved: torch.Tensor) -> torch.Tensor:
        """carved (B, G_c^3) -> (B, 3, 2, G_c, G_c): mean and max along each plane's normal,
        laid out as sample_triplane reads a plane."""
        b, n = carved.shape
        g = round(n ** (1.0 / 3.0))
        vol = carved.view(b, g, g, g)  # (B, x, y, z)
        planes = []
        for u, v in PLANE_AXES:
            normal = 1 + ({0, 1, 2} - {u, v}).pop()  # the volume axis the plane projects away
            proj = torch.stack([vol.mean(normal), vol.amax(normal)], dim=1)  # (B, 2, u, v)
            planes.append(proj.transpose(-1, -2))  # (B, 2, v, u): rows height, columns width
        return torch.stack(planes, dim=1)

    def forward(self, carved: torch.Tensor) -> torch.Tensor:
        proj = self.project(carved)  # (B, 3, 2, G_c, G_c)
        planes = []
        for i in range(len(PLANE_AXES)):
            resized = F.interpolate(proj[:, i], size=(self.resolution, self.resolution),
                                    mode="bilinear", align_corners=False)  # (B, 2, R, R)
            planes.append(self.convs[i](resized))  # (B, C_c, R, R)
        return torch.stack(planes, dim=1)


class CarveVolume(nn.Module):
    """3D convolutions over the carved grid (B, G_c^3) -> features (B, C_v, G_c/2, ...).

    The tri-plane projections lose where along a plane's normal the carving is full; these
    features give each query its carved neighbourhood in 3D (receptive field about 2/3 of the
    cube), so the residual can reason about local shape: a box's missing back face, a cup's
    inside.
    """

    def __init__(self, channels: int):
        super().__init__()
        half = max(channels // 2, 1)
        self.net = nn.Sequential(
            nn.Conv3d(1, half, 3, padding=1), nn.LeakyReLU(0.1),
            nn.Conv3d(half, channels, 3, stride=2, padding=1), nn.LeakyReLU(0.1),
            nn.Conv3d(channels, channels, 3, padding=1), nn.LeakyReLU(0.1),
            nn.Conv3d(channels, channels, 3, padding=2, dilation=2))

    def forward(self, carved: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """carved (B, G_c^3), points (B, Q, 3) canonical -> features (B, Q, C_v)."""
        b, n = carved.shape
        g = round(n ** (1.0 / 3.0))
        vol = self.net(carved.view(b, 1, g, g, g))  # (B, C_v, x, y, z)
        grid = points.flip(-1).view(b, 1, 1, -1, 3)  # grid_sample reads (z, y, x)
        out = F.grid_sample(vol, grid, mode="bilinear", padding_mode="border",
                            align_corners=False)  # (B, C_v, 1, 1, Q)
        return out.flatten(2).transpose(1, 2)


class ResidualGRAF(nn.Module):
    """Tri-plane GRAF whose occupancy logit is a residual on the carving's prior logit."""

    OUTSIDE_SIGMA = -12.0

    def __init__(self, cfg: CompletionConfig, latent_dim: int):
        super().__init__()
        self.prior_logit = cfg.prior_logit
        self.generator = TriplaneGenerator(latent_dim, cfg.triplane_channels, cfg.triplane_res)
        self.carve_planes = CarvePlanes(cfg.carve_channels, cfg.triplane_res)
        width = cfg.triplane_channels + cfg.carve_channels
        self.mlp = make_mlp([width + 4, cfg.decoder_hidden, cfg.decoder_hidden, 1])
        nn.init.zeros_(self.mlp[-1].weight)  # residual 0 at initialisation: the carving
        nn.init.zeros_(self.mlp[-1].bias)
        self.carve_volume = None
        if cfg.volume_channels > 0:  # a second residual, zero at initialisation, so a net
            # warm-started from tri-plane-only weights begins at their answer
            self.carve_volume = CarveVolume(cfg.volume_channels)
            self.volume_mlp = make_mlp([cfg.volume_channels + width + 4, cfg.decoder_hidden,
                                        cfg.decoder_hidden, 1])
            nn.init.zeros_(self.volume_mlp[-1].weight)
            nn.init.zeros_(self.volume_mlp[-1].bias)

    def make_planes(self, latent: torch.Tensor, carved: torch.Tensor) -> torch.Tensor:
        """latent (B, L), carved (B, G_c^3) in [0, 1] -> planes (B, 3, C + C_c, R, R)."""
        return torch.cat([self.generator(latent), self.carve_planes(carved)], dim=2)

    def query(self, planes: torch.Tensor, carved: torch.Tensor, points: torch.Tensor
              ) -> torch.Tensor:
        """planes (B, 3, C', R, R), carved (B, G_c^3), points (B, Q, 3) canonical -> sigma
        (B, Q); OUTSIDE_SIGMA outside the cube."""
        feat = sample_triplane(planes, points).sum(dim=1)  # (B, Q, C')
        c = interpolate_voxels(carved, points)  # (B, Q)
        local = torch.cat([feat, c.unsqueeze(-1), points], dim=-1)  # (B, Q, C' + 4)
        residual = self.mlp(local)[..., 0]
        if self.carve_volume is not None:
            vol = self.carve_volume(carved, points)  # (B, Q, C_v)
            residual = residual + self.volume_mlp(torch.cat([vol, local], dim=-1))[..., 0]
        sigma = SIGMA_HALF + self.prior_logit * (2.0 * c - 1.0) + residual
        inside = (points.abs() <= 1.0).all(dim=-1)
        return torch.where(inside, sigma, torch.full_like(sigma, self.OUTSIDE_SIGMA))


@dataclass
class CompletionInputs:
    """A batch of B objects. points_table (B, N, 3) metres and colors (B, N, 3) in [0, 1]: the
    object's observed points; boxes: SlotBoxes (B, 1), the geometric backend's boxes;
    carved (B, G_c^3) in [0, 1]: its carving resampled into each box's cube (C order)."""

    points_table: torch.Tensor
    colors: torch.Tensor
    boxes: SlotBoxes
    carved: torch.Tensor


@dataclass
class CompletionOutput:
    """shape_boxes / object_boxes: SlotBoxes (B, 1) before and after the refit; carved_shape /
    carved_object (B, G_c^3): the carving in each cube; shape_planes / object_planes
    (B, 3, C', R, R); shape_phi (B, G^3) on the shape voxels; distill_target (B, G^3): T_tr
    of the detached object-GRAF at the shape voxels; z_mu, z_logvar (B, L)."""

    shape_boxes: SlotBoxes
    object_boxes: SlotBoxes
    carved_shape: torch.Tensor
    carved_object: torch.Tensor
    shape_planes: torch.Tensor
    object_planes: torch.Tensor
    shape_phi: torch.Tensor
    distill_target: torch.Tensor
    z_mu: torch.Tensor
    z_logvar: torch.Tensor


def cube_boxes(center: torch.Tensor, rotation: torch.Tensor, extents: torch.Tensor,
               cfg: CompletionConfig) -> SlotBoxes:
    """SlotBoxes (B, 1) from box centres (B, 3), table_from_box rotations (B, 3, 3) and
    extents (B, 3) metres; cube edge = box_margin x the largest extent (>= min_box_m)."""
    size = (extents.max(-1).values * cfg.box_margin).clamp(min=cfg.min_box_m)  # (B,)
    return SlotBoxes(center[:, None], rotation[:, None], size[:, None], extents[:, None])


def box_features(boxes: SlotBoxes) -> torch.Tensor:
    """(B, BOX_FEATURES): the metric scale canonicalisation removes."""
    size = boxes.size[:, 0]  # (B,)
    return torch.cat([size[:, None] * 10.0, boxes.extents[:, 0] / size[:, None]], dim=-1)


class CompletionNet(nn.Module):
    """The per-object completion network (module docstring)."""

    def __init__(self, cfg: CompletionConfig):
        super().__init__()
        self.cfg = cfg
        latent = cfg.latent_dim + BOX_FEATURES
        self.shape_encoder = PointSetEncoder(cfg, INPUT_FEATURES, cfg.latent_dim)
        self.object_encoder = GaussianEncoder(cfg, INPUT_FEATURES)
        # start with little latent noise (std e^-2): the occupancy labels, not the sampling,
        # should shape the first steps
        nn.init.constant_(self.object_encoder.encoder.head[-1].bias[cfg.latent_dim:],
                          INITIAL_LOGVAR)
        self.shape_graf = ResidualGRAF(cfg, latent)
        self.object_graf = ResidualGRAF(cfg, latent)
        # marching-cubes level chosen on a validation split by training; stored with weights
        self.register_buffer("iso_level", torch.tensor(0.5))
        self.register_buffer("voxels_can", make_voxel_centres(cfg.shape_voxels),
                             persistent=False)

    def encode(self, encoder: nn.Module, inputs: CompletionInputs, boxes: SlotBoxes,
               carved: torch.Tensor) -> torch.Tensor:
        """Run encoder on the points in the canonical frame of boxes (B, 1); carved (B, G_c^3)
        is the carving in that cube."""
        can = canonicalise_points(inputs.points_table[:, None], boxes)[:, 0]  # (B, N, 3)
        c = interpolate_voxels(carved, can)  # (B, N)
        ones = torch.ones_like(c)
        feat = torch.cat([inputs.colors, can[..., 2:3], c[..., None], ones[..., None]], -1)
        return encoder(can, feat, ones)  # (B, N, INPUT_FEATURES) -> encoder output

    def forward(self, inputs: CompletionInputs, generator: NoiseSource = None
                ) -> CompletionOutput:
        shape_boxes = inputs.boxes
        e_k = self.encode(self.shape_encoder, inputs, shape_boxes, inputs.carved)  # (B, L)
        shape_planes = self.shape_graf.make_planes(
            torch.cat([e_k, box_features(shape_boxes)], -1), inputs.carved)
        b = e_k.shape[0]
        vox = self.voxels_can.unsqueeze(0).expand(b, -1, -1)  # (B, G^3, 3)
        shape_phi = occupancy_from_sigma(self.shape_graf.query(shape_planes, inputs.carved, vox))
        object_boxes = self.refit_boxes(shape_boxes, shape_phi, inputs.points_table)
        carved_object = self.resample_carving(inputs.carved, shape_boxes, object_boxes)
        mu, logvar = self.encode(self.object_encoder, inputs, object_boxes, carved_object)
        z = mu
        if self.training:
            z = mu + randn_rows(tuple(mu.shape), generator, mu.device) \
                * torch.exp(0.5 * logvar)
        object_planes = self.object_graf.make_planes(
            torch.cat([z, box_features(object_boxes)], -1), carved_object)
        object_phi = occupancy_from_sigma(self.object_graf.query(object_planes, carved_object,
                                                                 vox))  # (B, G^3)
        in_object = self.move_points(vox, shape_boxes, object_boxes)  # (B, G^3, 3)
        distill = interpolate_voxels(object_phi.detach(), in_object)
        return CompletionOutput(shape_boxes, object_boxes, inputs.carved, carved_object,
                                shape_planes, object_planes, shape_phi, distill, mu, logvar)

    @staticmethod
    def move_points(points_can: torch.Tensor, src: SlotBoxes, dst: SlotBoxes) -> torch.Tensor:
        """(B, Q, 3) canonical in src's cubes -> canonical in dst's cubes."""
        table = decanonicalise_points(points_can[:, None], src)
        return canonicalise_points(table, dst)[:, 0]

    def resample_carving(self, carved: torch.Tensor, src: SlotBoxes, dst: SlotBoxes
                         ) -> torch.Tensor:
        """carved (B, G_c^3) in src's cubes -> (B, G_c^3) trilinear in dst's cubes."""
        b = carved.shape[0]
        grid = make_voxel_centres(self.cfg.carve_res, carved.device).expand(b, -1, -1)
        return interpolate_voxels(carved, self.move_points(grid, dst, src))

    def refit_boxes(self, shape_boxes: SlotBoxes, shape_phi: torch.Tensor,
                    points_table: torch.Tensor) -> SlotBoxes:
        """Upright min-volume box over the completion voxels (phi > phi_T) and the observed
        points (perception.boxes, non-differentiable as in the paper): (B, 1) boxes."""
        b = shape_phi.shape[0]
        vox_table = decanonicalise_points(self.voxels_can.expand(b, 1, -1, -1), shape_boxes)
        vox_np = vox_table[:, 0].detach().float().cpu().numpy()  # (B, G^3, 3)
        occ_np = (shape_phi > self.cfg.occupancy_threshold).detach().cpu().numpy()
        pts_np = points_table.detach().float().cpu().numpy()  # (B, N, 3)
        centers, rots, exts = np.zeros((b, 3)), np.zeros((b, 3, 3)), np.zeros((b, 3))
        for i in range(b):
            box = fit_min_volume_box(np.concatenate([pts_np[i], vox_np[i][occ_np[i]]]),
                                     upright=True)
            centers[i], rots[i] = box.center, box.rotation
            exts[i] = np.maximum(box.extents, 1e-3)
        dev, dt = shape_phi.device, torch.float32
        return cube_boxes(torch.as_tensor(centers, device=dev, dtype=dt),
                          torch.as_tensor(rots, device=dev, dtype=dt),
                          torch.as_tensor(exts, device=dev, dtype=dt), self.cfg)

    def object_occupancy(self, out: CompletionOutput, points_can: torch.Tensor
                         ) -> torch.Tensor:
        """Object-GRAF phi (B, Q) at points (B, Q, 3) canonical in the object boxes."""
        return occupancy_from_sigma(self.object_graf.query(out.object_planes,
                                                           out.carved_object, points_can))

    def shape_occupancy(self, out: CompletionOutput, points_can: torch.Tensor) -> torch.Tensor:
        """Shape-GRAF phi (B, Q) at points (B, Q, 3) canonical in the shape boxes."""
        return occupancy_from_sigma(self.shape_graf.query(out.shape_planes, out.carved_shape,
                                                          points_can))
