"""Mass properties of a watertight mesh at uniform density."""
from __future__ import annotations

import numpy as np
import trimesh

from real2sim.errors import GeometryError
from real2sim.types import MassProperties


def compute_mass_properties(mesh: trimesh.Trimesh, density_kg_m3: float,
                            name: str = "object") -> MassProperties:
    """Mass, volume, centre of mass and inertia of a solid of uniform density.

    mesh: watertight, outward-wound, body (box) frame, metres.
    density_kg_m3: > 0.
    Returns inertia (3, 3) kg m^2 about the centre of mass, axes of the body frame.
    trimesh integrates with the divergence theorem at density 1 (Eberly's polyhedral mass
    properties), so volume-normalised quantities scale linearly with density.
    """
    if not (np.isfinite(density_kg_m3) and density_kg_m3 > 0):
        raise GeometryError(
            f"scene.density_kg_m3 = {density_kg_m3!r} must be a positive number (household "
            "objects: 200-1200)")
    if not mesh.is_watertight or not mesh.is_winding_consistent:
        raise GeometryError(
            f"{name}: mass properties need a watertight, consistently wound mesh; run "
            "make_watertight / repair_mesh_file first")
    props = trimesh.triangles.mass_properties(mesh.triangles, density=1.0)
    volume = float(props["volume"])
    if not volume > 0:
        raise GeometryError(
            f"{name}: mesh volume is {volume:.3g} m^3 (must be > 0); its faces point inwards or "
            "it is flat - run make_watertight first")
    inertia_unit = np.asarray(props["inertia"], float)  # about the com, density 1
    inertia = 0.5 * (inertia_unit + inertia_unit.T) * density_kg_m3
    return MassProperties(mass=volume * density_kg_m3, volume_m3=volume,
                          com=np.asarray(props["center_mass"], float), inertia=inertia)


def combine_mass_properties(parts: list[MassProperties]) -> MassProperties:
    """Mass properties of a body made of `parts` (each about its own com, same body frame):
    masses and volumes add, the com is the mass-weighted mean, inertias move to it by the
    parallel-axis theorem."""
    mass = sum(p.mass for p in parts)
    com = sum(p.mass * np.asarray(p.com, float) for p in parts) / mass
    inertia = np.zeros((3, 3))
    for p in parts:
        d = np.asarray(p.com, float) - com
        inertia += p.inertia + p.mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return MassProperties(mass=mass, volume_m3=sum(p.volume_m3 for p in parts), com=com,
                          inertia=inertia)


def hulls_mass_properties(hulls: list[trimesh.Trimesh], density_kg_m3: float,
                          name: str = "object") -> MassProperties:
    """Mass properties of the union of convex collision hulls (body frame) at one density, as
    MuJoCo would integrate each mesh geom; CoACD's parts barely overlap (docs/decomposition.md:
    total volume within 1-3 % of the mesh's), so the sum is the solid they describe."""
    if not hulls:
        raise GeometryError(f"{name}: no collision hulls to compute mass from; check the "
                            "object's convex decomposition")
    # .convex_hull: a part is a hull already; re-hulling makes it watertight by construction
    return combine_mass_properties([compute_mass_properties(h.convex_hull, density_kg_m3, name)
                                    for h in hulls])
