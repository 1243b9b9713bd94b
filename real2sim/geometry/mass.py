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
