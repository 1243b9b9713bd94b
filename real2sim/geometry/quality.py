"""How well a set of convex parts stands in for a watertight mesh (used to tune CoACD)."""
from __future__ import annotations

import numpy as np
import trimesh

PLANE_TOLERANCE_M = 1e-9  # a point this close outside a hull face still counts as inside


def inside_convex(points: np.ndarray, hull: trimesh.Trimesh) -> np.ndarray:
    """(N,) bool: which points (N, 3) lie inside the convex mesh `hull` (half-space test)."""
    normals = hull.face_normals  # (F, 3) outward
    offsets = np.einsum("ij,ij->i", normals, hull.triangles[:, 0])  # (F,)
    return (points @ normals.T - offsets <= PLANE_TOLERANCE_M).all(axis=1)


def measure_decomposition(mesh: trimesh.Trimesh, parts: list[trimesh.Trimesh],
                          samples: int = 20000, seed: int = 0) -> dict:
    """Volume ratio and volume IoU of the union of convex `parts` with watertight `mesh`.

    Returns {"mesh_volume_m3", "parts_volume_m3", "volume_ratio" (sum of part volumes / mesh
    volume; overlaps count twice, so > 1 means hull excess or overlap), "iou" (Monte Carlo
    estimate from `samples` seeded uniform points in the joint bounding box), "parts"}.
    Standard error of the IoU is about sqrt(iou (1 - iou) / hits), ~0.002 at 20k points.
    """
    mesh_volume = float(mesh.volume)
    parts_volume = float(sum(p.volume for p in parts))
    corners = np.vstack([mesh.bounds] + [p.bounds for p in parts])
    low, high = corners.min(axis=0), corners.max(axis=0)
    rng = np.random.default_rng(seed)
    points = rng.uniform(low, high, size=(samples, 3))  # (N, 3) metres
    in_mesh = mesh.contains(points)
    in_parts = np.zeros(samples, bool)
    for part in parts:
        in_parts |= inside_convex(points, part)
    union = np.count_nonzero(in_mesh | in_parts)
    iou = np.count_nonzero(in_mesh & in_parts) / union if union else 0.0
    return {"mesh_volume_m3": mesh_volume, "parts_volume_m3": parts_volume,
            "volume_ratio": parts_volume / mesh_volume if mesh_volume > 0 else float("inf"),
            "iou": float(iou), "parts": len(parts)}
