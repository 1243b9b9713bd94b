"""USD export: pxr opens it, its UsdPhysics rigid bodies, colliders and mass properties agree
with the MJCF (world transforms computed by USD itself)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from export_checks import assert_matches_mjcf, mjcf_truth, pose_matrix, transform
from real2sim.export.writer import export_scene

pxr = pytest.importorskip("pxr")
from pxr import Gf, Usd, UsdGeom, UsdPhysics, UsdShade  # noqa: E402

_KIND = {"Cube": "box", "Sphere": "sphere", "Cylinder": "cylinder", "Capsule": "capsule",
         "Plane": "plane", "Mesh": "mesh"}


@pytest.fixture(scope="module")
def usd_dirs(scene_dir, tmp_path_factory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("usd") / "out"
    export_scene(scene_dir, "usd", out)
    return scene_dir, out


def _world_pose(cache: UsdGeom.XformCache, prim) -> tuple[np.ndarray, np.ndarray]:
    """(world_from_prim without scale (4, 4), scale (3,)); USD matrices are row-vector."""
    matrix = np.array(cache.GetLocalToWorldTransform(prim), dtype=float).T
    scale = np.linalg.norm(matrix[:3, :3], axis=0)
    return pose_matrix(matrix[:3, 3], matrix[:3, :3] / scale), scale


def _collider(prim, cache: UsdGeom.XformCache) -> dict:
    pose, scale = _world_pose(cache, prim)
    kind = _KIND[prim.GetTypeName()]
    size, vertices = np.zeros(3), None
    if kind == "box":
        size = UsdGeom.Cube(prim).GetSizeAttr().Get() / 2 * scale
    elif kind == "sphere":
        size[0] = UsdGeom.Sphere(prim).GetRadiusAttr().Get()
    elif kind in ("cylinder", "capsule"):
        gprim = (UsdGeom.Cylinder if kind == "cylinder" else UsdGeom.Capsule)(prim)
        assert gprim.GetAxisAttr().Get() == "Z"
        size[:2] = gprim.GetRadiusAttr().Get(), gprim.GetHeightAttr().Get() / 2
    elif kind == "plane":
        assert UsdGeom.Plane(prim).GetAxisAttr().Get() == "Z"
    elif kind == "mesh":
        assert UsdPhysics.MeshCollisionAPI(prim).GetApproximationAttr().Get() == "convexHull"
        vertices = transform(pose, np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(), dtype=float))
    return {"kind": kind, "size": size, "pose": pose, "vertices": vertices}


def read_usd(path: Path) -> tuple[Usd.Stage, dict]:
    stage = Usd.Stage.Open(str(path))
    assert stage is not None
    cache = UsdGeom.XformCache()
    links = {}
    for link in stage.GetDefaultPrim().GetChildren():
        if not link.IsA(UsdGeom.Xform):
            continue
        rigid = link.HasAPI(UsdPhysics.RigidBodyAPI)
        entry = {"fixed": not rigid, "mass": 0.0, "com": np.zeros(3), "inertia": np.zeros((3, 3)),
                 "colliders": {}}
        if rigid:
            mass = UsdPhysics.MassAPI(link)
            world_from_link, _ = _world_pose(cache, link)
            axes = mass.GetPrincipalAxesAttr().Get()
            rot_axes = np.array(Gf.Matrix3d(Gf.Quatd(axes)), dtype=float).T  # column vectors
            rot = world_from_link[:3, :3] @ rot_axes
            entry.update(mass=mass.GetMassAttr().Get(),
                         com=transform(world_from_link, np.array(mass.GetCenterOfMassAttr().Get())),
                         inertia=rot @ np.diag(mass.GetDiagonalInertiaAttr().Get()) @ rot.T)
        for child in link.GetChildren():
            if child.HasAPI(UsdPhysics.CollisionAPI):
                entry["colliders"][child.GetName()] = _collider(child, cache)
        links[link.GetName()] = entry
    return stage, links


def test_usd_matches_mjcf(usd_dirs):
    scene_dir, out = usd_dirs
    _, exported = read_usd(out / "scene.usda")
    assert_matches_mjcf(exported, mjcf_truth(scene_dir / "scene.xml"))


def test_usd_stage_units_gravity_and_render_split(usd_dirs):
    _, out = usd_dirs
    stage = Usd.Stage.Open(str(out / "scene.usda"))
    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    scene = UsdPhysics.Scene(stage.GetPrimAtPath("/World/PhysicsScene"))
    assert scene.GetGravityMagnitudeAttr().Get() == pytest.approx(9.81)
    assert tuple(scene.GetGravityDirectionAttr().Get()) == (0, 0, -1)
    for prim in stage.Traverse():
        if prim.HasAPI(UsdPhysics.CollisionAPI):  # colliders are not rendered, visuals are
            assert UsdGeom.Imageable(prim).GetPurposeAttr().Get() == "guide"
        elif prim.IsA(UsdGeom.Mesh):
            assert UsdGeom.Imageable(prim).GetPurposeAttr().Get() == "default"
            assert UsdGeom.Gprim(prim).GetDisplayColorAttr().Get()


def test_usd_binds_friction_materials(mixed_scene_dir, tmp_path):
    export_scene(mixed_scene_dir, "usd", tmp_path / "out")
    stage = Usd.Stage.Open(str(tmp_path / "out" / "scene.usda"))

    def friction(path: str) -> float:
        prim = stage.GetPrimAtPath(path)
        material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial("physics")
        api = UsdPhysics.MaterialAPI(material.GetPrim())
        assert api.GetStaticFrictionAttr().Get() == pytest.approx(api.GetDynamicFrictionAttr().Get())
        return api.GetDynamicFrictionAttr().Get()

    assert friction("/World/object_03/object_03_collision_00") == pytest.approx(0.55)
    assert friction("/World/object_00/object_00_collision") == pytest.approx(0.8)
