"""USD with UsdPhysics (Isaac Sim, Omniverse): the scene as one scene.usda, meshes inline.

/World is the default prim (z up, metres, kilograms). Each object is an Xform with
RigidBodyAPI and MassAPI (mass, centre of mass, principal inertia and axes: MuJoCo's own
numbers, so PhysX computes nothing from the colliders). Colliders are prims with CollisionAPI:
Cube (scaled to the box), Sphere, Cylinder, Capsule and Plane natively, meshes with
MeshCollisionAPI approximation "convexHull" over the hull MuJoCo collides with; collider prims
have purpose "guide" so only the visual meshes render. Fixed links (table, static parts, floor)
are colliders without a rigid body: static in PhysX. Sliding friction becomes a physics material
(static = dynamic friction) bound to each collider; gravity is the PhysicsScene's.

pxr is imported inside write_usd only: a plain `real2sim build` never loads it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from real2sim.export.scene import ExportScene, Link, Shape
from real2sim.export.text import fmt, plane_half_extents
from real2sim.io.atomic import atomic_write_bytes

SCENE_USD = "scene.usda"
ROOT = "/World"
MATERIALS = f"{ROOT}/PhysicsMaterials"


def write_usd(scene: ExportScene, out_dir: Path) -> list[str]:
    """Write scene.usda into `out_dir` (an existing folder). Returns the paths written."""
    from pxr import Gf, Usd, UsdGeom, UsdPhysics

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, ROOT)
    stage.SetDefaultPrim(world.GetPrim())
    physics_scene = UsdPhysics.Scene.Define(stage, f"{ROOT}/PhysicsScene")
    magnitude = float(np.linalg.norm(scene.gravity))
    direction = scene.gravity / magnitude if magnitude > 0 else np.array([0.0, 0.0, -1.0])
    physics_scene.CreateGravityDirectionAttr(Gf.Vec3f(*map(float, direction)))
    physics_scene.CreateGravityMagnitudeAttr(magnitude)
    materials = _friction_materials(stage, scene)
    for link in scene.links:
        xform = UsdGeom.Xform.Define(stage, f"{ROOT}/{link.name}")
        _set_pose(xform, link.pos, link.quat)
        if not link.fixed:
            _rigid_body(xform.GetPrim(), link)
        for shape in link.colliders:
            prim = _define_shape(stage, f"{ROOT}/{link.name}/{shape.name}", shape)
            _make_collider(prim, shape, materials[fmt(shape.friction)])
        for shape in link.visuals:
            prim = _define_shape(stage, f"{ROOT}/{link.name}/{shape.name}", shape)
            gprim = UsdGeom.Gprim(prim)
            gprim.CreateDisplayColorAttr([Gf.Vec3f(*map(float, shape.rgba[:3]))])
            gprim.CreateDisplayOpacityAttr([float(shape.rgba[3])])
    text = stage.GetRootLayer().ExportToString()
    atomic_write_bytes(out_dir / SCENE_USD, text.encode("utf-8"))
    return [SCENE_USD]


def _friction_materials(stage, scene: ExportScene) -> dict:
    """One physics material per distinct sliding friction, named after its value."""
    from pxr import UsdPhysics, UsdShade
    frictions = sorted({fmt(s.friction) for link in scene.links for s in link.colliders},
                       key=float)
    if frictions:
        stage.DefinePrim(MATERIALS, "Scope")
    materials = {}
    for value in frictions:
        material = UsdShade.Material.Define(stage, f"{MATERIALS}/friction_{value.replace('.', '_')}")
        api = UsdPhysics.MaterialAPI.Apply(material.GetPrim())
        api.CreateStaticFrictionAttr(float(value))
        api.CreateDynamicFrictionAttr(float(value))
        materials[value] = material
    return materials


def _set_pose(xformable, pos: np.ndarray, quat: np.ndarray, scale: np.ndarray | None = None) -> None:
    from pxr import Gf, UsdGeom
    precision = UsdGeom.XformOp.PrecisionDouble
    xformable.AddTranslateOp(precision).Set(Gf.Vec3d(*map(float, pos)))
    w, x, y, z = (float(q) for q in quat)
    xformable.AddOrientOp(precision).Set(Gf.Quatd(w, Gf.Vec3d(x, y, z)))
    if scale is not None:
        xformable.AddScaleOp(precision).Set(Gf.Vec3d(*map(float, scale)))


def _rigid_body(prim, link: Link) -> None:
    from pxr import Gf, UsdPhysics
    UsdPhysics.RigidBodyAPI.Apply(prim)
    mass = UsdPhysics.MassAPI.Apply(prim)
    mass.CreateMassAttr(float(link.mass))
    mass.CreateCenterOfMassAttr(Gf.Vec3f(*map(float, link.com)))
    mass.CreateDiagonalInertiaAttr(Gf.Vec3f(*map(float, link.principal_inertia)))
    w, x, y, z = (float(q) for q in link.inertia_quat)
    mass.CreatePrincipalAxesAttr(Gf.Quatf(w, Gf.Vec3f(x, y, z)))


def _define_shape(stage, path: str, shape: Shape):
    """The UsdGeom prim of one shape, posed in its link; returns the Usd.Prim."""
    from pxr import Gf, Usd, UsdGeom
    size = shape.size
    scale = None
    if shape.kind == "box":  # a cube of edge 2 scaled by the half extents
        gprim = UsdGeom.Cube.Define(stage, path)
        gprim.CreateSizeAttr(2.0)
        scale = size
    elif shape.kind == "sphere":
        gprim = UsdGeom.Sphere.Define(stage, path)
        gprim.CreateRadiusAttr(float(size[0]))
    elif shape.kind in ("cylinder", "capsule"):  # USD's height: the cylinder part, like MuJoCo
        gprim = (UsdGeom.Cylinder if shape.kind == "cylinder" else UsdGeom.Capsule).Define(stage, path)
        gprim.CreateRadiusAttr(float(size[0]))
        gprim.CreateHeightAttr(float(2.0 * size[1]))
        gprim.CreateAxisAttr(UsdGeom.Tokens.z)
    elif shape.kind == "plane":
        gprim = UsdGeom.Plane.Define(stage, path)
        half_x, half_y = plane_half_extents(shape)
        gprim.CreateWidthAttr(2.0 * half_x)
        gprim.CreateLengthAttr(2.0 * half_y)
        gprim.CreateAxisAttr(UsdGeom.Tokens.z)
    elif shape.kind == "mesh":
        gprim = UsdGeom.Mesh.Define(stage, path)
        gprim.CreatePointsAttr([Gf.Vec3f(*map(float, v)) for v in shape.vertices])
        gprim.CreateFaceVertexCountsAttr([3] * len(shape.faces))
        gprim.CreateFaceVertexIndicesAttr([int(i) for i in shape.faces.reshape(-1)])
        gprim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    else:  # scene.read_scene admits only the kinds above
        raise AssertionError(f"unhandled shape kind {shape.kind}")
    _set_pose(gprim, shape.pos, shape.quat, scale)
    extent = UsdGeom.Boundable.ComputeExtentFromPlugins(gprim, Usd.TimeCode.Default())
    if extent is not None:
        gprim.CreateExtentAttr(extent)
    return gprim.GetPrim()


def _make_collider(prim, shape: Shape, material) -> None:
    from pxr import UsdGeom, UsdPhysics, UsdShade
    UsdPhysics.CollisionAPI.Apply(prim)
    if shape.kind == "mesh":
        UsdPhysics.MeshCollisionAPI.Apply(prim).CreateApproximationAttr(UsdPhysics.Tokens.convexHull)
    UsdGeom.Imageable(prim).CreatePurposeAttr(UsdGeom.Tokens.guide)
    binding = UsdShade.MaterialBindingAPI.Apply(prim)
    binding.Bind(material, UsdShade.Tokens.weakerThanDescendants, "physics")
