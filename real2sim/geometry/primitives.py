"""Fit a MuJoCo primitive (box, cylinder, sphere, capsule) to an object's completed mesh and
its observed points.

The mesh lives in the object's box frame, whose axes are the axes of its min-volume oriented
box, so every candidate starts axis-aligned in that frame: a box the size of the mesh's bounds,
a cylinder or capsule along each of the three axes (radius from the two other extents), a
sphere, each shrunk uniformly (SHRINK_SCALES) to its lowest error. The best start of each kind is
then fitted by robust least squares (centre, a turn about z, sizes) to the mesh surface and the
observed points together: the box frame of a partial view is a few degrees and millimetres off,
and the bounds of a completed mesh are set by its bumps, so the starts alone put a can's
observed side 3-6 mm from the cylinder that fits it. Errors are exact distances to each
primitive's surface (signed distance functions below): the RMS over the mesh surface (face
centroids weighted by face area) and the median and 90th percentile over the observed points;
a candidate whose volume differs from the mesh's by more than cfg.max_volume_rtol is rejected.

Mass properties of a primitive are MuJoCo's formulas for the same geom and density
(user_objects.cc), so the explicit inertial we write is what MuJoCo would compute.
"""
from __future__ import annotations

import dataclasses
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
CONTAINER_PARTS = ("shell", "coacd")  # collision.container_parts
# geometry/shell.py's first cut makes this many wedges, so collision.shell_max_parts is at
# least this; here, not there, so checking a config does not import trimesh and scipy
SHELL_SECTORS = 12
SHRINK_SCALES = np.linspace(0.9, 1.0, 11)  # sizes tried, as fractions of the bounds' size
_SIZE_PARAMS = {"box": 3, "sphere": 1, "cylinder": 2, "capsule": 2}  # free MuJoCo sizes
REFINE_POINTS = 256  # mesh surface samples and observed points each, in the refinement
REFINE_SCALE_M = 0.002  # residuals beyond ~2 mm count less (soft L1): bumps, bled points
REFINE_MAX_EVALUATIONS = 20
REFINE_START_MAX_M = 0.008  # starts further than this from the mesh or the photo stay as they are
REFINE_TOLERANCE = 1e-4  # relative change of cost and parameters that ends the refinement
BASE_SLACK_M = 0.0005  # a refined fit this far below its mesh's lowest point is refitted on it
# Rotation (3, 3) whose third column (MuJoCo's cylinder/capsule axis, local z) is body axis a.
_AXIS_ROTATIONS = (np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
                   np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
                   np.eye(3))


def signed_distance(kind: str, size: np.ndarray, points_local: np.ndarray) -> np.ndarray:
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
    return float(np.sqrt(np.sum(weights * signed_distance(kind, size, points_local) ** 2)))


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


def _sample_rows(points: np.ndarray, count: int) -> np.ndarray:
    """A deterministic, evenly strided subset of at most `count` rows."""
    if len(points) <= count:
        return points
    return points[np.linspace(0, len(points) - 1, count).astype(int)]


def _yaw(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _unpack(kind: str, rotation: np.ndarray, params: np.ndarray):
    """(centre (3,), rotation (3, 3), MuJoCo size (3,)) of refinement parameters: the centre,
    a turn about the body's z axis (the table's up for upright boxes) and the sizes."""
    size = np.zeros(3)
    n = _SIZE_PARAMS[kind]
    size[:n] = np.abs(params[4:4 + n])
    return params[:3], _yaw(params[3]) @ rotation, size


def _refine(kind: str, size: np.ndarray, rotation: np.ndarray, centre: np.ndarray,
            surface: np.ndarray, observed: np.ndarray, floor: float | None = None):
    """Centre, turn and sizes of one candidate fitted to the mesh surface samples and the
    observed points at once (robust least squares: points bled from a neighbour or a
    completed bump weigh little); (centre, rotation, size). floor: the primitive's lowest
    point is held there (the centre's height follows the sizes), or None."""
    from scipy.optimize import least_squares

    def residuals(params: np.ndarray) -> np.ndarray:
        c, rot, sz = _unpack(kind, rotation, params)
        if floor is not None:
            c = _not_below(kind, sz, c, rot, floor, lower=True)
        return signed_distance(kind, sz, (np.concatenate([surface, observed]) - c) @ rot)

    start = np.concatenate([centre, [0.0], size[:_SIZE_PARAMS[kind]]])
    solution = least_squares(residuals, start, loss="soft_l1", f_scale=REFINE_SCALE_M,
                             x_scale=0.01, max_nfev=REFINE_MAX_EVALUATIONS,
                             ftol=REFINE_TOLERANCE, xtol=REFINE_TOLERANCE)
    c, rot, sz = _unpack(kind, rotation, solution.x)
    return (c if floor is None else _not_below(kind, sz, c, rot, floor, lower=True)), rot, sz


def _lowest_z(kind: str, size: np.ndarray, pos: np.ndarray, rotation: np.ndarray) -> float:
    """The primitive's lowest point along the body's z axis (the table's up)."""
    axis_z = abs(float(rotation[2, 2]))  # z part of the geom's own z axis
    if kind == "box":
        return float(pos[2] - np.abs(rotation[2, :]) @ size)
    if kind == "sphere":
        return float(pos[2] - size[0])
    if kind == "cylinder":
        return float(pos[2] - axis_z * size[1] - size[0] * math.sqrt(max(0.0, 1.0 - axis_z ** 2)))
    return float(pos[2] - axis_z * size[1] - size[0])  # capsule


def _not_below(kind: str, size: np.ndarray, pos: np.ndarray, rotation: np.ndarray,
               floor: float, lower: bool = False) -> np.ndarray:
    """pos raised so the primitive does not reach below floor (the mesh's lowest point: where
    it stands on the table); a refined fit that sinks into the table would otherwise be lifted
    out of it, body and all, and float above its photographed pose. lower: also lowered onto
    floor when above it (the base held there)."""
    sunk = floor - _lowest_z(kind, size, pos, rotation)
    return pos + np.array([0.0, 0.0, sunk]) if sunk > 0 or lower else pos


def observed_errors(kind: str, size: np.ndarray, points_local: np.ndarray | None
                     ) -> tuple[float, float]:
    """(median, 90th percentile) distance (m) of observed points (N, 3), primitive frame, to
    the surface; (0, 0) without points."""
    if points_local is None or len(points_local) == 0:
        return 0.0, 0.0
    d = np.abs(signed_distance(kind, size, points_local))
    return float(np.median(d)), float(np.percentile(d, 90))


def fit_primitive(mesh: trimesh.Trimesh, cfg: CollisionConfig,
                  observed_body: np.ndarray | None = None,
                  depth_noise_m: tuple[float, float] = (0.0, 0.0)) -> CollisionPrimitive | None:
    """The best-fitting primitive of a watertight mesh (box frame, metres), or None when
    cfg.mode is "mesh". With mode "auto" the caller keeps it only when `accepted`; with
    "primitive" it is used whatever its error. Deterministic (no random sampling).

    observed_body: (N, 3) the object's observed points in the box frame, metres, or None.
    The completion guesses the unseen side (often flat, so a ball can complete boxy); the
    observed surface is real. depth_noise_m: the support plane's (median, 90th percentile)
    residual (TablePlane.noise_m); the observed-point bars rise with it (tolerances_for_noise).
    Of primitive_candidates, an accepted one beats one that is not, one within cfg's own bars
    beats one accepted only for the noise (a real can's box fit passed the raised bars with a
    lower error than its cylinder, which passed the fixed ones), then the lowest mesh RMS +
    2 x observed median wins."""
    check_collision_config(cfg)
    if cfg.mode == "mesh" or len(mesh.faces) == 0:
        return None
    found = primitive_candidates(mesh, tolerances_for_noise(cfg, depth_noise_m), observed_body)
    return max(found, key=lambda fit: (fit.accepted, meets_tolerances(fit, cfg), -fit_error(fit)))


def primitive_candidates(mesh: trimesh.Trimesh, cfg: CollisionConfig,
                         observed_body: np.ndarray | None = None) -> list[CollisionPrimitive]:
    """One refined candidate per kind, with its errors and `accepted` under cfg's tolerances.

    Each candidate starts at the mesh's bounds (shrunk to its best RMS); the best start of each
    kind is then fitted to the mesh and the observed points together (centre, turn about z,
    sizes). It is accepted when the mesh surface (RMS), the observed points (median and 90th
    percentile) and the volume all agree with it (meets_tolerances)."""
    lo, hi = mesh.bounds
    centre = (lo + hi) / 2.0
    areas = mesh.area_faces
    faces_centre = mesh.triangles_center
    weights = areas / areas.sum()
    volume = abs(float(mesh.volume))
    observed = None if observed_body is None else np.asarray(observed_body, float)
    surface = _sample_rows(faces_centre[np.argsort(-areas, kind="stable")], REFINE_POINTS)
    observed_few = (np.zeros((0, 3)) if observed is None
                    else _sample_rows(observed, REFINE_POINTS))
    starts = []
    for kind, bounds_size, rotation in _candidates(lo, hi):
        if not np.all(bounds_size[:1] > 0):
            continue
        local = (faces_centre - centre) @ rotation  # (F, 3) rows: p_local = R^T p
        # The bounds are set by the outermost bumps: shrink uniformly to the best RMS.
        rms, size = min(((_rms(kind, scale * bounds_size, local, weights), scale * bounds_size)
                         for scale in SHRINK_SCALES), key=lambda fit: fit[0])
        starts.append((rms, kind, size, rotation))
    found = []
    for start_rms, kind, size, rotation in _best_start_per_kind(starts):
        pos, rot = centre, rotation
        start_median, _ = observed_errors(kind, size, (observed_few - centre) @ rotation)
        # Refining a start further off never reached the tolerances on the held-out scenes
        # (accepted fits started 1.1-7.3 mm off); mode "primitive" writes the best anyway.
        if cfg.mode == "primitive" or max(start_rms, start_median) <= REFINE_START_MAX_M:
            pos, rot, size = _refine(kind, size, rotation, centre, surface, observed_few)
            if _lowest_z(kind, size, pos, rot) < lo[2] - BASE_SLACK_M:
                # it sank below the base it stands on: fit again with the base held there
                # (raising the sunk fit alone kept its sizes, and 9 of 30 primitives of
                # their own kind failed the tolerances so on the held-out scenes)
                pos, rot, size = _refine(kind, size, rot, pos, surface, observed_few, lo[2])
            pos = _not_below(kind, size, pos, rot, lo[2])
        rms = _rms(kind, size, (faces_centre - pos) @ rot, weights)
        median, p90 = observed_errors(kind, size, None if observed is None
                                       else (observed - pos) @ rot)
        volume_error = abs(primitive_volume(kind, size) - volume) / max(volume, 1e-12)
        candidate = CollisionPrimitive(kind=kind, size=np.round(size, 7), pos_body=pos,
                                       rotation_body=rot, rms_m=rms, volume_error=volume_error,
                                       accepted=False, observed_median_m=median,
                                       observed_p90_m=p90)
        candidate.accepted = meets_tolerances(candidate, cfg)
        found.append(candidate)
    return found


def meets_tolerances(fit: CollisionPrimitive, cfg: CollisionConfig) -> bool:
    """True when the fit's errors are all within cfg's tolerances."""
    return bool(fit.rms_m <= cfg.max_rms_m and fit.observed_median_m <= cfg.max_observed_median_m
                and fit.observed_p90_m <= cfg.max_observed_p90_m
                and fit.volume_error <= cfg.max_volume_rtol)


def tolerances_for_noise(cfg: CollisionConfig, noise_m: tuple[float, float]) -> CollisionConfig:
    """cfg with its observed-point bars (median, 90th percentile) raised to cfg.noise_scale x
    the depth noise measured on the support plane (TablePlane.noise_m), never lowered."""
    median, p90 = (cfg.noise_scale * float(v) for v in noise_m)
    return dataclasses.replace(cfg, max_observed_median_m=max(cfg.max_observed_median_m, median),
                               max_observed_p90_m=max(cfg.max_observed_p90_m, p90))


def _best_start_per_kind(starts: list[tuple]) -> list[tuple]:
    """The lowest-RMS start of each kind (a can's cylinder start can rank below three box
    and capsule starts by mesh RMS, yet fit its observed side far better once refined)."""
    best: dict[str, tuple] = {}
    for start in sorted(starts, key=lambda s: s[0]):
        best.setdefault(start[1], start)
    return list(best.values())


def fit_error(fit: CollisionPrimitive) -> float:
    """The error that ranks candidates (m): the observed points are real and the completed
    mesh a guess, so the observed median counts twice."""
    return fit.rms_m + 2.0 * fit.observed_median_m


def check_collision_config(cfg: CollisionConfig) -> None:
    """Raise ConfigError for an unknown mode or a non-positive tolerance."""
    if cfg.mode not in COLLISION_MODES:
        raise ConfigError(f"collision.mode = {cfg.mode!r}; valid: {', '.join(COLLISION_MODES)} "
                          "(--collision auto|primitive|mesh)")
    tolerances = {name: getattr(cfg, name) for name in (
        "max_rms_m", "max_observed_median_m", "max_observed_p90_m", "max_volume_rtol")}
    bad = [f"collision.{name} = {value}" for name, value in tolerances.items() if not value > 0]
    if cfg.container_parts not in CONTAINER_PARTS:
        raise ConfigError(f"collision.container_parts = {cfg.container_parts!r}; valid: "
                          f"{', '.join(CONTAINER_PARTS)}")
    if cfg.shell_max_parts < SHELL_SECTORS:
        raise ConfigError(f"collision.shell_max_parts = {cfg.shell_max_parts} must be >= "
                          f"{SHELL_SECTORS} (the first cut makes that many wedges; default "
                          f"{CollisionConfig().shell_max_parts})")
    if not cfg.noise_scale >= 0:
        raise ConfigError(f"collision.noise_scale = {cfg.noise_scale} must be >= 0 (default "
                          f"{CollisionConfig().noise_scale}; 0 keeps the observed bars fixed)")
    if bad:
        defaults = CollisionConfig()
        raise ConfigError(f"{', '.join(bad)}: every primitive tolerance must be > 0 (defaults "
                          + ", ".join(f"{getattr(defaults, name)}" for name in tolerances) + ")")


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
