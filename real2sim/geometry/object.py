"""One object's occupancy grid -> visual mesh, convex collision parts and mass properties.

Flags an ObjectGeometry can carry:
  "visual_hull_fallback": no watertight mesh could be made; visual is the convex hull.
  "hull_fallback": CoACD failed; the single collision part is the convex hull.
"""
from __future__ import annotations

import trimesh

from real2sim.config import DecompositionConfig, MeshConfig
from real2sim.geometry.decompose import decompose_many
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


def build_objects_geometry(grids: list[OccupancyGrid], names: list[str], mesh_cfg: MeshConfig,
                           dec_cfg: DecompositionConfig, density: float) -> list[ObjectGeometry]:
    """Geometry of each object: watertight visual mesh, CoACD collision parts (decomposed in
    parallel, dec_cfg.workers processes) and mass at `density` kg/m^3; results in input order.

    grids: one OccupancyGrid per object, box frame; names: one MJCF name per grid, used in
    errors. Raises GeometryError naming the object when its grid holds no solid.
    """
    if len(grids) != len(names):
        raise GeometryError(f"build_objects_geometry: {len(grids)} grids but {len(names)} names; "
                            "pass one name per grid")
    visuals, flags = [], []
    for grid, name in zip(grids, names):
        visual, repair_flags = build_visual_mesh(grid, mesh_cfg, name)
        visuals.append(visual)
        flags.append(repair_flags)
    masses = [compute_mass_properties(v, density, n) for v, n in zip(visuals, names)]
    decomposed = decompose_many(visuals, dec_cfg, names)
    return [ObjectGeometry(visual=v, collision_parts=parts, mass=m,
                           flags=sorted(set(f + part_flags)))
            for v, m, f, (parts, part_flags) in zip(visuals, masses, flags, decomposed)]
