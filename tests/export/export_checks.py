"""What an export must agree with, read straight from MuJoCo (not through real2sim.export), and
the one comparison every format's test runs.

Both sides are described in the scene frame (MuJoCo's world) in MuJoCo's own size convention:
    {link: {"fixed": bool, "mass": kg, "com": (3,), "inertia": (3, 3) kg m^2 about the com,
            "colliders": {geom name: {"kind", "size": (3,), "pose": (4, 4) world_from_shape,
                                      "vertices": (V, 3) world, or None}}}}
A format's reader turns its own file back into this, so poses, masses, inertia and every
collider's type, size, pose and hull vertices are compared one to one.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial import cKDTree

_KIND = {mujoco.mjtGeom.mjGEOM_PLANE: "plane", mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
         mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule", mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
         mujoco.mjtGeom.mjGEOM_BOX: "box", mujoco.mjtGeom.mjGEOM_MESH: "mesh"}
POS_TOL = 2e-6  # m: 9 significant digits in XML, float32 in USD, 1 um OBJ rounding
ROT_TOL = 2e-6  # max abs difference of rotation matrix entries


def pose_matrix(pos, rotation) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(rotation, dtype=float).reshape(3, 3)
    pose[:3, 3] = pos
    return pose


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF/SDF fixed-axis roll-pitch-yaw: Rz(yaw) Ry(pitch) Rx(roll), written out here."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def transform(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    return np.asarray(points, dtype=float) @ pose[:3, :3].T + pose[:3, 3]


def _hull_vertices_local(model: mujoco.MjModel, mesh: int) -> np.ndarray:
    """MuJoCo's own convex hull of a mesh (mesh_graph: numvert, numface,
    vert_edgeadr[numvert], vert_globalid[numvert], ...)."""
    v0 = model.mesh_vertadr[mesh]
    vertices = model.mesh_vert[v0:v0 + model.mesh_vertnum[mesh]].astype(float)
    adr = model.mesh_graphadr[mesh]
    if adr < 0:
        return vertices
    numvert = model.mesh_graph[adr]
    return vertices[model.mesh_graph[adr + 2 + numvert:adr + 2 + 2 * numvert]]


def mjcf_truth(scene_xml: Path) -> dict:
    """The scene as MuJoCo simulates it (after mj_forward at qpos0)."""
    model = mujoco.MjModel.from_xml_path(str(scene_xml))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    links: dict[str, dict] = {}
    for body in range(1, model.nbody):
        rot = data.ximat[body].reshape(3, 3)
        links[model.body(body).name] = {
            "fixed": False, "mass": float(model.body_mass[body]), "com": data.xipos[body].copy(),
            "inertia": rot @ np.diag(model.body_inertia[body]) @ rot.T, "colliders": {}}
    for geom in range(model.ngeom):
        if not (model.geom_contype[geom] or model.geom_conaffinity[geom]):
            continue
        name = model.geom(geom).name
        body = model.geom_bodyid[geom]
        link = model.body(body).name if body else re.sub(r"_(collision|visual)(_\d+)?$", "", name)
        entry = links.setdefault(link, {"fixed": True, "mass": 0.0, "com": np.zeros(3),
                                        "inertia": np.zeros((3, 3)), "colliders": {}})
        pose = pose_matrix(data.geom_xpos[geom], data.geom_xmat[geom])
        kind = _KIND[int(model.geom_type[geom])]
        vertices = (transform(pose, _hull_vertices_local(model, model.geom_dataid[geom]))
                    if kind == "mesh" else None)
        entry["colliders"][name] = {"kind": kind, "size": model.geom_size[geom].copy(),
                                    "pose": pose, "vertices": vertices}
    return links


def assert_same_vertices(actual: np.ndarray, expected: np.ndarray, where: str) -> None:
    assert len(actual) == len(expected), f"{where}: {len(actual)} vertices, MJCF hull has {len(expected)}"
    gap_out = cKDTree(expected).query(actual)[0].max()
    gap_in = cKDTree(actual).query(expected)[0].max()
    assert max(gap_out, gap_in) < 5 * POS_TOL, f"{where}: vertices off by {max(gap_out, gap_in):.2e} m"


def assert_pose_close(actual: np.ndarray, expected: np.ndarray, where: str) -> None:
    assert np.abs(actual[:3, 3] - expected[:3, 3]).max() < POS_TOL, \
        f"{where}: position {actual[:3, 3]} != MJCF {expected[:3, 3]}"
    assert np.abs(actual[:3, :3] - expected[:3, :3]).max() < ROT_TOL, f"{where}: rotation differs"


def assert_matches_mjcf(exported: dict, truth: dict, skip_kinds: tuple[str, ...] = ()) -> None:
    """Every link and collider of `truth` is in `exported` with the same mass, inertia, pose,
    kind, size and hull vertices. skip_kinds: MJCF kinds the format rewrites (checked by that
    format's own test)."""
    assert sorted(exported) == sorted(truth)
    for name, want in truth.items():
        got = exported[name]
        assert got["fixed"] == want["fixed"], name
        assert sorted(got["colliders"]) == sorted(want["colliders"]), name
        if not want["fixed"]:
            assert abs(got["mass"] - want["mass"]) <= 1e-6 * want["mass"], name
            np.testing.assert_allclose(got["com"], want["com"], atol=POS_TOL, err_msg=name)
            scale = np.abs(want["inertia"]).max()
            np.testing.assert_allclose(got["inertia"], want["inertia"], atol=1e-5 * scale,
                                       err_msg=f"{name} inertia")
        for geom, want_shape in want["colliders"].items():
            if want_shape["kind"] in skip_kinds:
                continue
            shape = got["colliders"][geom]
            where = f"{name}/{geom}"
            assert shape["kind"] == want_shape["kind"], where
            assert_pose_close(shape["pose"], want_shape["pose"], where)
            if want_shape["kind"] == "mesh":
                assert_same_vertices(shape["vertices"], want_shape["vertices"], where)
            elif want_shape["kind"] != "plane":
                np.testing.assert_allclose(shape["size"], want_shape["size"], atol=1e-8,
                                           err_msg=where)


def capsule_gap(points_world: np.ndarray, shape: dict) -> float:
    """Largest |distance to the capsule's surface| of points, metres (MuJoCo capsule)."""
    local = transform(np.linalg.inv(shape["pose"]), points_world)
    radius, half = shape["size"][0], shape["size"][1]
    axial = np.clip(local[:, 2], -half, half)
    nearest = np.stack([np.zeros_like(axial), np.zeros_like(axial), axial], axis=1)
    return float(np.abs(np.linalg.norm(local - nearest, axis=1) - radius).max())
