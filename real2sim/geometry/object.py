"""One object's occupancy grid -> visual mesh, convex collision parts and mass properties.

Flags an ObjectGeometry can carry:
  "visual_hull_fallback": no watertight mesh could be made; visual is the convex hull.
  "hull_fallback": CoACD failed; the single collision part is the convex hull.
"""
from __future__ import annotations

import trimesh

from real2sim.config import DecompositionConfig, MeshConfig
from real2sim.geometry.decompose import decompose_convex, decompose_many
from real2sim.geometry.marching import extract_mesh
from real2sim.geometry.mass import compute_mass_properties
from real2sim.geometry.repair import make_watertight
from real2sim.errors import GeometryError
from real2sim.types import ObjectGeometry, OccupancyGrid


def build_visual_mesh(grid: OccupancyGrid, cfg: MeshConfig,
                      name: str = "object") -> tuple[trimesh.Trimesh, list[str]]:
    """Watertight visual mesh of `grid` in the box frame, and the repair flags."""
    mesh = make_watertight(extract_mesh(grid, cfg, name), cfg, name)
    return mesh, list(mesh.metadata.get("flags", []))


def _grid_of(source) -> OccupancyGrid:
    # Accept an ObjectEstimate too (architecture.md passes the estimate): use its grid.
    return getattr(source, "grid", source)


def build_object_geometry(grid: OccupancyGrid, mesh_cfg: MeshConfig,
                          dec_cfg: DecompositionConfig, density: float,
                          name: str = "object") -> ObjectGeometry:
    """Geometry of one object: visual mesh, CoACD parts, mass at `density` kg/m^3.

    grid: the object's OccupancyGrid (or an ObjectEstimate holding one), box frame.
    Raises GeometryError naming `name` when the grid holds no solid.
    """
    visual, flags = build_visual_mesh(_grid_of(grid), mesh_cfg, name)
    mass = compute_mass_properties(visual, density, name)
    parts, part_flags = decompose_convex(visual, dec_cfg, name)
    return ObjectGeometry(visual=visual, collision_parts=parts, mass=mass,
                          flags=sorted(set(flags + part_flags)))


def build_objects_geometry(grids: list[OccupancyGrid], names: list[str], mesh_cfg: MeshConfig,
                           dec_cfg: DecompositionConfig, density: float) -> list[ObjectGeometry]:
    """build_object_geometry for many objects, decomposing them in parallel
    (dec_cfg.workers processes); results in input order."""
    if len(grids) != len(names):
        raise GeometryError(f"build_objects_geometry: {len(grids)} grids but {len(names)} names; "
                            "pass one name per grid")
    visuals, flags = [], []
    for grid, name in zip(grids, names):
        visual, repair_flags = build_visual_mesh(_grid_of(grid), mesh_cfg, name)
        visuals.append(visual)
        flags.append(repair_flags)
    masses = [compute_mass_properties(v, density, n) for v, n in zip(visuals, names)]
    decomposed = decompose_many(visuals, dec_cfg, names)
    return [ObjectGeometry(visual=v, collision_parts=parts, mass=m,
                           flags=sorted(set(f + part_flags)))
            for v, m, f, (parts, part_flags) in zip(visuals, masses, flags, decomposed)]
