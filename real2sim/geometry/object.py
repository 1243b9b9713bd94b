"""One object's occupancy grid -> visual mesh, collision geometry (a primitive or convex parts)
and mass properties.

Flags an ObjectGeometry can carry:
  "visual_hull_fallback": no watertight mesh could be made; visual is the convex hull.
  "hull_fallback": CoACD failed; the single collision part is the convex hull.
  "shell_parts": a hollow container's parts are wedges of its shell (geometry/shell.py).
"""
from __future__ import annotations

import numpy as np
import trimesh

from real2sim.config import CollisionConfig, DecompositionConfig, MeshConfig
from real2sim.geometry.decompose import DecompositionBatch, single_hull
from real2sim.geometry.marching import extract_mesh
from real2sim.geometry.mass import compute_mass_properties, hulls_mass_properties
from real2sim.geometry.primitives import fit_primitive, primitive_mass_properties, primitive_mesh
from real2sim.geometry.repair import make_watertight
from real2sim.geometry.shell import shell_parts
from real2sim.errors import GeometryError
from real2sim.types import ObjectGeometry, OccupancyGrid

SHELL_PARTS = "shell_parts"


def build_visual_mesh(grid: OccupancyGrid, cfg: MeshConfig,
                      name: str = "object") -> tuple[trimesh.Trimesh, list[str]]:
    """Watertight visual mesh of `grid` in the box frame, and the repair flags."""
    mesh = make_watertight(extract_mesh(grid, cfg, name), cfg, name)
    return mesh, list(mesh.metadata.get("flags", []))


def add_hulls(batch: DecompositionBatch, visual: trimesh.Trimesh, grid: OccupancyGrid, name: str,
              axis: tuple[np.ndarray, np.ndarray] | None, cfg: CollisionConfig) -> None:
    """Queue the object's convex parts: a hollow container's shell wedges (axis given, shell
    on and the mesh not one hull already), else CoACD's parts."""
    if axis is not None and cfg.container_parts == "shell":
        single = single_hull(visual, batch.cfg)
        parts = single or shell_parts(visual, grid, axis[0], axis[1], cfg.shell_max_parts,
                                      batch.cfg.max_ch_vertex)
        if parts:
            batch.add_parts(visual, name, parts, [] if single else [SHELL_PARTS])
            return
    batch.add(visual, name)


def build_objects_geometry(grids: list[OccupancyGrid], names: list[str], mesh_cfg: MeshConfig,
                           dec_cfg: DecompositionConfig, densities: float | list[float],
                           collision_cfg: CollisionConfig | None = None,
                           observed_body: list[np.ndarray] | None = None,
                           primitive_allowed: list[bool] | None = None,
                           depth_noise_m: tuple[float, float] = (0.0, 0.0),
                           shell_axes: list[tuple[np.ndarray, np.ndarray] | None] | None = None
                           ) -> list[ObjectGeometry]:
    """Geometry of each object: watertight visual mesh, collision geometry and mass at its
    density (kg/m^3; one value for all, or one per grid); results in input order.

    Collision geometry (collision_cfg.mode): a fitted MuJoCo primitive when it fits ("auto") or
    always ("primitive"), else CoACD convex parts (dec_cfg.workers processes; an object's
    CoACD starts as soon as its primitive is refused, while the next object is meshed). Mass and inertia come from what is written: the primitive, or the hulls.
    grids: one OccupancyGrid per object, box frame; names: one MJCF name per grid, used in
    errors; observed_body: one (N, 3) array of observed points per grid, box frame, metres
    (a primitive must fit them too); primitive_allowed: per grid, False writes hulls even
    where a primitive fits (the pipeline's fallback for a primitive that did not stand);
    depth_noise_m: the support plane's residual, which raises the observed-point bars
    (primitives.fit_primitive); shell_axes: per grid, (a point on the axis (3,), the unit axis
    out of the opening (3,)), box frame, of a container perception hollowed, else None: its
    hulls are wedges of its shell (collision.container_parts = "shell").
    Raises GeometryError naming the object when its grid holds no solid.
    """
    collision_cfg = CollisionConfig() if collision_cfg is None else collision_cfg
    if len(grids) != len(names):
        raise GeometryError(f"build_objects_geometry: {len(grids)} grids but {len(names)} names; "
                            "pass one name per grid")
    if not isinstance(densities, (list, tuple)):
        densities = [densities] * len(grids)
    observed_body = observed_body or [None] * len(grids)
    allowed = primitive_allowed or [True] * len(grids)
    axes = shell_axes or [None] * len(grids)
    visuals, flags, fits, chosen = [], [], [], []
    batch = DecompositionBatch(dec_cfg)  # CoACD runs on one object while the next is meshed
    try:
        for grid, name, points, ok, axis in zip(grids, names, observed_body, allowed, axes):
            visual, repair_flags = build_visual_mesh(grid, mesh_cfg, name)
            fit = fit_primitive(visual, collision_cfg, points, depth_noise_m)
            use = fit is not None and ok and (fit.accepted or collision_cfg.mode == "primitive")
            visuals.append(visual)
            flags.append(repair_flags)
            fits.append(fit)
            chosen.append(fit if use else None)
            if not use:
                add_hulls(batch, visual, grid, name, axis, collision_cfg)
    except BaseException:
        batch.cancel()
        raise
    decomposed = iter(batch.results())
    geometries = []
    for i, (visual, name, density) in enumerate(zip(visuals, names, densities)):
        if chosen[i] is not None:
            parts, part_flags = [primitive_mesh(chosen[i])], []
            mass = primitive_mass_properties(chosen[i], density)
        else:
            compute_mass_properties(visual, density, name)  # the visual must be a solid
            parts, part_flags = next(decomposed)
            mass = hulls_mass_properties(parts, density, name)
        geometries.append(ObjectGeometry(visual=visual, collision_parts=parts, mass=mass,
                                         flags=sorted(set(flags[i] + part_flags)),
                                         primitive=chosen[i], primitive_fit=fits[i]))
    return geometries
