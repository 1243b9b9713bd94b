"""Losses and metrics of the completion net (model/completion.py).

- occupancy: BCE of phi against the true mesh's inside labels at the cached queries (uniform
  in the enlarged cube and near the surface), for the shape-GRAF (in the input box's cube) and
  the object-GRAF (in the refit box's cube); queries outside a GRAF's cube are left out (the
  GRAF is empty there by construction). Not in the paper: the synthetic generator knows every
  mesh, and supervision is what makes a CPU run learn shapes (issue 12).
- shape: the paper's self-distillation, KL(Ber(T_tr(object-GRAF)) || Ber(shape-GRAF)) at the
  shape voxels, teacher detached.
- kl: optional KL(q(z_k) || N(0, I)) (off by default, as in the paper).
Letters: B objects, Q queries, G shape voxels per edge.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from real2sim.model.completion import CompletionInputs, CompletionNet, CompletionOutput
from real2sim.model.compose import SlotBoxes, interpolate_voxels

EPS = 1e-4


@dataclass(frozen=True)
class CompletionLossWeights:
    occupancy_shape: float = 1.0  # BCE of the shape-GRAF (it drives the box refit)
    occupancy_object: float = 1.0  # BCE of the object-GRAF (it becomes the mesh)
    shape: float = 0.5  # L_shape self-distillation (paper: 1; the BCE carries most signal)
    kl: float = 0.0  # KL on z_k; the paper lists none


@dataclass
class CompletionBatch:
    """Collated samples: points_table (B, N, 3) metres, colors (B, N, 3) in [0, 1], boxes
    SlotBoxes (B, 1), carved (B, G_c^3) in [0, 1], queries (B, Q, 3) canonical in the boxes'
    cubes, labels (B, Q) in {0, 1}, uniform (B, Q) bool (the uniform queries, for IoU)."""

    points_table: torch.Tensor
    colors: torch.Tensor
    boxes: SlotBoxes
    carved: torch.Tensor
    queries: torch.Tensor
    labels: torch.Tensor
    uniform: torch.Tensor

    def inputs(self) -> CompletionInputs:
        """What the network reads (the labels stay here)."""
        return CompletionInputs(self.points_table, self.colors, self.boxes, self.carved)


def masked_bce(phi: torch.Tensor, labels: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """BCE of phi (B, Q) in [0, 1) against labels (B, Q): each object's mean over its mask
    (B, Q) bool, then the batch mean (every object weighs the same, whatever share of its
    queries the mask keeps, and the value does not depend on which objects share a batch:
    data-parallel ranks)."""
    bce = F.binary_cross_entropy(phi.clamp(EPS, 1 - EPS), labels, reduction="none")
    mask = mask.to(bce.dtype)
    return ((bce * mask).sum(1) / mask.sum(1).clamp(min=1)).mean()


def bernoulli_kl(target: torch.Tensor, pred: torch.Tensor) -> torch.Tensor:
    """Mean KL(Ber(target) || Ber(pred)) over all elements."""
    t, p = target.clamp(EPS, 1 - EPS), pred.clamp(EPS, 1 - EPS)
    return (t * (t / p).log() + (1 - t) * ((1 - t) / (1 - p)).log()).mean()


def inside_cube(points_can: torch.Tensor) -> torch.Tensor:
    """(B, Q) bool: canonical points (B, Q, 3) inside [-1, 1]^3."""
    return (points_can.abs() <= 1.0).all(-1)


def volume_iou(inside_pred: torch.Tensor, labels: torch.Tensor, mask: torch.Tensor
               ) -> torch.Tensor:
    """(B,) IoU of predicted (B, Q) bool and true (B, Q) labels over mask (B, Q) samples."""
    y = labels > 0.5
    inter = (inside_pred & y & mask).sum(-1).float()
    union = ((inside_pred | y) & mask).sum(-1).float()
    return inter / union.clamp(min=1)


def object_queries(model: CompletionNet, out: CompletionOutput, batch: CompletionBatch
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """The batch's queries in the refit cubes (B, Q, 3) and the object-GRAF phi there (B, Q)."""
    q_obj = model.move_points(batch.queries, out.shape_boxes, out.object_boxes)
    return q_obj, model.object_occupancy(out, q_obj)


def completion_losses(model: CompletionNet, out: CompletionOutput, batch: CompletionBatch,
                      weights: CompletionLossWeights) -> dict[str, torch.Tensor]:
    """Weighted terms and their total, plus detached metrics (iou, carved_iou: volume IoU of
    the object-GRAF at phi > 0.5 and of the carving at c > 0.5, uniform queries)."""
    phi_shape = model.shape_occupancy(out, batch.queries)  # (B, Q)
    occ_shape = masked_bce(phi_shape, batch.labels, inside_cube(batch.queries))
    q_obj, phi_obj = object_queries(model, out, batch)
    occ_object = masked_bce(phi_obj, batch.labels, inside_cube(q_obj))
    shape = bernoulli_kl(out.distill_target, out.shape_phi)
    kl = 0.5 * (out.z_mu ** 2 + out.z_logvar.exp() - 1 - out.z_logvar).sum(-1).mean()
    total = (weights.occupancy_shape * occ_shape + weights.occupancy_object * occ_object
             + weights.shape * shape + weights.kl * kl)
    with torch.no_grad():
        mask = batch.uniform
        iou = volume_iou(phi_obj > 0.5, batch.labels, mask & inside_cube(q_obj)).mean()
        carved = interpolate_voxels(batch.carved, batch.queries) > 0.5
        carved_iou = volume_iou(carved, batch.labels, mask & inside_cube(batch.queries)).mean()
    return {"total": total, "occ_shape": occ_shape.detach(), "occ_object": occ_object.detach(),
            "shape": shape.detach(), "kl": kl.detach(), "iou": iou, "carved_iou": carved_iou}
