"""Fit a MuJoCo primitive (box, cylinder, sphere, capsule) to an object's completed mesh.

The mesh lives in the object's box frame, whose axes are the axes of its min-volume oriented
box, so every candidate is axis-aligned in that frame: a box the size of the mesh's bounds, a
cylinder or capsule along each of the three axes (radius from the two other extents), a sphere,
each shrunk uniformly (SHRINK_SCALES) to its lowest error. The fit error is the RMS distance from the mesh surface (face centroids weighted by face area)
to the candidate's surface, exact for each primitive (signed distance functions below). A
candidate whose volume differs from the mesh's by more than cfg.max_volume_rtol is rejected.

Mass properties of a primitive are MuJoCo's formulas for the same geom and density
(user_objects.cc), so the explicit inertial we write is what MuJoCo would compute.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from real2sim.config import CollisionConfig
from real2sim.errors import ConfigError
from real2sim.types import CollisionPrimitive, MassProperties

if TYPE_CHECKING:
    import trimesh

PRIMITIVE_KINDS = ("box", "cylinder", "sphere", "capsule")
COLLISION_MODES = ("auto", "primitive", "mesh")
SHRINK_SCALES = np.linspace(0.9, 1.0, 11)  # sizes tried, as fractions of the bounds' size
# Rotation (3, 3) whose third column (MuJoCo's cylinder/capsule axis, local z) is body axis a.
_AXIS_ROTATIONS = (np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
                   np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
                   np.eye(3))


def _signed_distance(kind: str, size: np.ndarray, points_local: np.ndarray) -> np.ndarray:
    """(N,) signed distance of points (N, 3), primitive frame, to the primitive's surface."""
    if kind == "box":
        q = np.abs(points_local) - size
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    if kind == "sphere":
        return np.linalg.norm(points_local, axis=1) - size[0]
    if kind == "cylinder":
        d = np.stack([np.linalg.norm(points_local[:, :2], axis=1) - size[0],
                      np.abs(points_local[:, 2]) - size[1]], axis=1)
        return np.linalg.norm(np.maximum(d, 0.0), axis=1) + np.minimum(d.max(axis=1), 0.0)
    # capsule: distance to the axis segment z in [-half, half], minus the radius
    nearest = np.zeros_like(points_local)
    nearest[:, 2] = np.clip(points_local[:, 2], -size[1], size[1])
    return np.linalg.norm(points_local - nearest, axis=1) - size[0]


def _rms(kind: str, size: np.ndarray, points_local: np.ndarray, weights: np.ndarray) -> float:
    """Weighted RMS distance (m) of points (N, 3), primitive frame, to the surface."""
    return float(np.sqrt(np.sum(weights * _signed_distance(kind, size, points_local) ** 2)))


def _observed_error(kind: str, size: np.ndarray, points_local: np.ndarray | None) -> float:
    """Median distance (m) of observed points (N, 3), primitive frame, to the surface; robust
    to sensor noise, flying pixels and points bled from a neighbour. 0 without points."""
    if points_local is None or len(points_local) == 0:
        return 0.0
    return float(np.median(np.abs(_signed_distance(kind, size, points_local))))


def primitive_volume(kind: str, size: np.ndarray) -> float:
    """Volume (m^3) of a primitive with MuJoCo size semantics (half sizes, radius first)."""
    if kind == "box":
        return float(8.0 * np.prod(size[:3]))
    if kind == "sphere":
        return float(4.0 / 3.0 * math.pi * size[0] ** 3)
    cylinder = math.pi * size[0] ** 2 * 2.0 * size[1]
    return float(cylinder + (4.0 / 3.0 * math.pi * size[0] ** 3 if kind == "capsule" else 0.0))


def _candidates(lo: np.ndarray, hi: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(kind, size (3,), rotation (3, 3)) of each axis-aligned candidate for bounds lo..hi."""
    half = (hi - lo) / 2.0
    found = [("box", half.copy(), np.eye(3)),
             ("sphere", np.array([half.mean(), 0.0, 0.0]), np.eye(3))]
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        radius = float(half[others].mean())
        found.append(("cylinder", np.array([radius, half[axis], 0.0]), _AXIS_ROTATIONS[axis]))
        if half[axis] > radius:
            found.append(("capsule", np.array([radius, half[axis] - radius, 0.0]),
                          _AXIS_ROTATIONS[axis]))
    return found


def fit_primitive(mesh: trimesh.Trimesh, cfg: CollisionConfig,
                  observed_body: np.ndarray | None = None) -> CollisionPrimitive | None:
    """The best-fitting primitive of a watertight mesh (box frame, metres), or None when
    cfg.mode is "mesh". With mode "auto" the caller keeps it only when `accepted`; with
    "primitive" it is used whatever its error. Deterministic (no sampling).

    observed_body: (N, 3) the object's observed points in the box frame, metres, or None.
    The completion guesses the unseen side (often flat, so a ball can complete boxy); the
    observed surface is real, so the observed points' median distance to a candidate must
    also be within cfg.max_rms_m, and the candidate with the lowest of the two errors'
    maximum wins."""
    check_collision_config(cfg)
    if cfg.mode == "mesh" or len(mesh.faces) == 0:
        return None
    lo, hi = mesh.bounds
    centre = (lo + hi) / 2.0
    areas = mesh.area_faces
    samples = mesh.triangles_center - centre  # (F, 3) centred on the bounds
    weights = areas / areas.sum()
    volume = abs(float(mesh.volume))
    best = None
    for kind, bounds_size, rotation in _candidates(lo, hi):
        if not np.all(bounds_size[:1] > 0):
            continue
        local = samples @ rotation  # (F, 3) rows: p_local = R^T p
        observed_local = None if observed_body is None else (observed_body - centre) @ rotation
        # The bounds are set by the outermost bumps: shrink uniformly to the best RMS.
        fits = [(_rms(kind, scale * bounds_size, local, weights), scale * bounds_size)
                for scale in SHRINK_SCALES]
        rms, size = min(fits, key=lambda fit: fit[0])
        observed_error = _observed_error(kind, size, observed_local)
        volume_error = abs(primitive_volume(kind, size) - volume) / max(volume, 1e-12)
        accepted = bool(max(rms, observed_error) <= cfg.max_rms_m
                        and volume_error <= cfg.max_volume_rtol)
        candidate = CollisionPrimitive(kind=kind, size=np.round(size, 7), pos_body=centre,
                                       rotation_body=rotation, rms_m=rms,
                                       volume_error=volume_error, accepted=accepted,
                                       observed_median_m=observed_error)
        score = (accepted, -max(rms, observed_error))
        if best is None or score > (best.accepted, -max(best.rms_m, best.observed_median_m)):
            best = candidate
    return best


def check_collision_config(cfg: CollisionConfig) -> None:
    """Raise ConfigError for an unknown mode or a non-positive tolerance."""
    if cfg.mode not in COLLISION_MODES:
        raise ConfigError(f"collision.mode = {cfg.mode!r}; valid: {', '.join(COLLISION_MODES)} "
                          "(--collision auto|primitive|mesh)")
    if not (cfg.max_rms_m > 0 and cfg.max_volume_rtol > 0):
        raise ConfigError(f"collision.max_rms_m = {cfg.max_rms_m} and collision.max_volume_rtol "
                          f"= {cfg.max_volume_rtol} must both be > 0 (defaults 0.0035, 0.15)")


def primitive_mass_properties(primitive: CollisionPrimitive,
                              density_kg_m3: float) -> MassProperties:
    """MuJoCo's mass, centre of mass and inertia (body frame) of the primitive geom."""
    r, h = float(primitive.size[0]), float(primitive.size[1])
    volume = primitive_volume(primitive.kind, primitive.size)
    mass = density_kg_m3 * volume
    if primitive.kind == "box":
        x, y, z = (float(v) for v in primitive.size)
        diag = mass / 3.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])
    elif primitive.kind == "sphere":
        diag = np.full(3, 0.4 * mass * r * r)
    elif primitive.kind == "cylinder":
        lateral = mass * (3.0 * r * r + 4.0 * h * h) / 12.0
        diag = np.array([lateral, lateral, 0.5 * mass * r * r])
    else:  # capsule: MuJoCo's cylinder plus two hemispheres
        height = 2.0 * h
        m_sphere = density_kg_m3 * 4.0 / 3.0 * math.pi * r ** 3
        m_cyl = density_kg_m3 * math.pi * r * r * height
        lateral = (m_cyl * (3.0 * r * r + height * height) / 12.0
                   + m_sphere * (0.4 * r * r + height * height / 4.0 + 3.0 * height * r / 8.0))
        diag = np.array([lateral, lateral, m_cyl * r * r / 2.0 + m_sphere * 0.4 * r * r])
    rotation = np.asarray(primitive.rotation_body, dtype=float)
    inertia = rotation @ np.diag(diag) @ rotation.T
    return MassProperties(mass=mass, volume_m3=volume,
                          com=np.asarray(primitive.pos_body, dtype=float).copy(), inertia=inertia)


def primitive_mesh(primitive: CollisionPrimitive) -> trimesh.Trimesh:
    """A convex triangle mesh of the primitive in the body frame (32 segments round), for the
    code that needs vertices (table extent, overlap bounds, evaluation)."""
    import trimesh  # local: build_scene checks the collision config before its first stage
    kind, size = primitive.kind, np.asarray(primitive.size, dtype=float)
    if kind == "box":
        mesh = trimesh.creation.box(extents=2.0 * size[:3])
    elif kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=32)
    else:
        mesh = trimesh.creation.capsule(radius=size[0], height=2.0 * size[1], count=[16, 16])
    pose = np.eye(4)
    pose[:3, :3] = primitive.rotation_body
    pose[:3, 3] = primitive.pos_body
    return mesh.apply_transform(pose)
