"""Marching cubes: an object's occupancy grid -> a closed triangle mesh in its box frame."""
from __future__ import annotations

import numpy as np
from scipy import ndimage
import trimesh
from skimage.measure import marching_cubes

from real2sim.config import MeshConfig
from real2sim.errors import GeometryError
from real2sim.types import OccupancyGrid


def check_grid(grid: OccupancyGrid, name: str = "object") -> np.ndarray:
    """Validate `grid` and return its occupancy as (Gx, Gy, Gz) float32, NaN-free."""
    occ = np.asarray(grid.occupancy)
    if occ.ndim != 3 or min(occ.shape) < 1:
        raise GeometryError(
            f"{name}: occupancy grid must be 3-D (Gx, Gy, Gz), got shape {occ.shape}; "
            "pass the grid of one object")
    if not np.isfinite(occ).all():
        raise GeometryError(
            f"{name}: occupancy grid holds NaN/inf values; clip the network output to [0, 1]")
    if not (np.isfinite(grid.voxel_size) and grid.voxel_size > 0):
        raise GeometryError(
            f"{name}: voxel_size must be a positive number of metres, got {grid.voxel_size!r}")
    origin = np.asarray(grid.origin_box, dtype=float)
    if origin.shape != (3,) or not np.isfinite(origin).all():
        raise GeometryError(f"{name}: origin_box must be 3 finite numbers, got {grid.origin_box!r}")
    return occ.astype(np.float32, copy=False)


def orient_outward(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """New mesh with every face flipped when the signed volume is negative (inward normals).

    Built fresh rather than with Trimesh.invert(): cached face normals of split/concatenated
    meshes can survive an in-place flip.
    """
    faces = np.asarray(mesh.faces)
    if mesh.volume < 0:
        faces = faces[:, ::-1]
    return trimesh.Trimesh(np.array(mesh.vertices, float), np.ascontiguousarray(faces),
                           process=False)


def blur_keeping_volume(occ: np.ndarray, iso_level: float, sigma_voxels: float
                        ) -> tuple[np.ndarray, float]:
    """Gaussian-blurred grid and the iso level at which it holds as many voxels as `occ` did
    at `iso_level`: the blur rounds corners, and a fixed level would shrink small objects
    (a 4-voxel cube loses half its volume at 0.5). The level stays within [0.2, 0.8]."""
    blurred = ndimage.gaussian_filter(occ, sigma_voxels, mode="constant")
    count = int((occ > iso_level).sum())
    if count == 0:
        return occ, iso_level
    values = np.sort(blurred, axis=None)[::-1]
    level = float(np.clip(values[count - 1], 0.2, 0.8))
    if float(blurred.max()) <= level:
        return occ, iso_level
    return blurred, level


_RUNS = (np.ones((3, 1, 1), bool), np.ones((1, 3, 1), bool), np.ones((1, 1, 3), bool))


def restore_sheets(occ: np.ndarray, blurred: np.ndarray, iso_level: float, level: float,
                   min_voxels: int) -> np.ndarray:
    """`blurred` with the sheets the blur erased put back about one voxel thick.

    A plate's floor or a bowl's wall is often one or two voxels of a learned grid at 0.5-0.65;
    the blur spreads it below the volume-keeping level and the mesh loses it (7 of 27 dev
    containers had no floor). Put back: solid voxels of a run at most two long along some
    axis that fell below `level`, in 26-connected patches of at least `min_voxels` (smaller
    patches are noise on solid objects, docs/results.md "Session 29"). A put-back voxel gets
    2 * level - blurred, so the iso-surface crosses about half a voxel either side of it.
    """
    solid = occ > iso_level
    candidates = solid & (blurred <= level)
    if int(candidates.sum()) < min_voxels:
        return blurred
    # the runs only need the solid around the candidates: work in their bounds plus 2 voxels
    where = np.argwhere(candidates)
    lo, hi = np.maximum(where.min(axis=0) - 2, 0), where.max(axis=0) + 3
    window = tuple(slice(a, b) for a, b in zip(lo, hi))
    solid_w = solid[window]
    thin = np.zeros_like(solid_w)
    for run in _RUNS:
        thin |= solid_w & ~ndimage.binary_opening(solid_w, run, border_value=0)
    labels, _ = ndimage.label(thin & candidates[window], np.ones((3, 3, 3), bool))
    keep = np.bincount(labels.ravel()) >= min_voxels
    keep[0] = False
    put_back = keep[labels]
    if not put_back.any():
        return blurred
    out = blurred.copy()
    part = out[window]
    part[put_back] = np.maximum(part[put_back], 2 * level - part[put_back])
    return out


def sheet_min_voxels(cfg: MeshConfig, voxel_size: float) -> int:
    """cfg.sheet_min_area_m2 as a count of voxels one voxel thick (0: never restore)."""
    if cfg.sheet_min_area_m2 <= 0:
        return 0
    return max(1, int(np.ceil(cfg.sheet_min_area_m2 / voxel_size ** 2)))


def extract_mesh(grid: OccupancyGrid, cfg: MeshConfig, name: str = "object") -> trimesh.Trimesh:
    """Iso-surface of `grid` at cfg.iso_level as a closed mesh in the box frame, metres.

    The grid is padded with one empty voxel on every side, so an object touching the grid's
    border is still closed there (flat cap on the border) instead of leaving a hole.
    The padded grid is blurred (Gaussian, cfg.occupancy_blur_voxels) so carving noise does
    not become surface detail that convex decomposition must follow; thin sheets the blur
    erases are put back (restore_sheets, cfg.sheet_min_area_m2). Vertex index coordinates
    i map to box coordinates origin_box + (i - pad) * voxel_size.

    Components: every connected component whose volume exceeds cfg.min_volume_m3 is kept
    (a detached handle stays part of the object); smaller ones are flakes and are dropped.
    The result has outward normals (positive volume).

    Raises GeometryError naming `name` when no voxel is above the level or every component is
    below cfg.min_volume_m3.
    """
    occ = check_grid(grid, name)
    if not 0.0 < cfg.iso_level < 1.0:
        raise GeometryError(
            f"mesh.iso_level = {cfg.iso_level} is outside (0, 1); occupancies are probabilities, "
            "use e.g. 0.5")
    if float(occ.max()) <= cfg.iso_level:
        raise GeometryError(
            f"{name}: no voxel of its occupancy grid is above iso_level {cfg.iso_level} "
            f"(max {float(occ.max()):.3f}); the object is empty - lower mesh.iso_level or check "
            "the perception output")
    pad = 1 + int(np.ceil(3 * cfg.occupancy_blur_voxels))  # room for the blur to fade to 0
    padded = np.pad(occ, pad, mode="constant", constant_values=0.0)
    level = cfg.iso_level
    vs = float(grid.voxel_size)
    if cfg.occupancy_blur_voxels > 0:
        blurred, level = blur_keeping_volume(padded, cfg.iso_level, cfg.occupancy_blur_voxels)
        min_voxels = sheet_min_voxels(cfg, vs)
        if min_voxels and blurred is not padded:
            blurred = restore_sheets(padded, blurred, cfg.iso_level, level, min_voxels)
        padded = blurred
    verts_idx, faces, _, _ = marching_cubes(padded, level=level, allow_degenerate=False)
    verts_box = np.asarray(grid.origin_box, float) + (verts_idx - pad) * vs  # (V, 3) metres
    mesh = trimesh.Trimesh(verts_box, faces, process=True)
    return keep_solid_components(mesh, cfg.min_volume_m3, name)


def keep_solid_components(mesh: trimesh.Trimesh, min_volume_m3: float,
                          name: str = "object") -> trimesh.Trimesh:
    """Outward-oriented union of the components of `mesh` larger than `min_volume_m3`."""
    parts = [orient_outward(p) for p in mesh.split(only_watertight=False)]
    if not parts:
        raise GeometryError(f"{name}: marching cubes produced no triangles; the grid is empty")
    volumes = np.array([abs(p.volume) for p in parts])
    keep = [p for p, v in zip(parts, volumes) if v > min_volume_m3]
    if not keep:
        raise GeometryError(
            f"{name}: its largest solid is {volumes.max():.3g} m^3, below mesh.min_volume_m3 = "
            f"{min_volume_m3:.3g}; it is a flake, not an object (lower mesh.min_volume_m3 to "
            "keep it)")
    # Order by volume (largest first), then by centroid, so the output is deterministic.
    keep.sort(key=lambda p: (-round(abs(p.volume), 15), tuple(np.round(p.centroid, 9))))
    merged = keep[0] if len(keep) == 1 else trimesh.util.concatenate(keep)
    return orient_outward(merged)
