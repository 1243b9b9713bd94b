"""What `real2sim diff` compares: flat records of every element of a compiled MuJoCo model.

extract_records(model) -> {element: {key: {field: value}}}; keys follow the matching rules of
sim/diff.py's module docstring (names, else "parent/kind[index]"). One function per element
kind; each reads the model (and, for world poses, MjData at qpos0) and nothing else.
"""
from __future__ import annotations

import hashlib

import mujoco
import numpy as np

ELEMENTS = ("option", "body", "joint", "geom", "mesh", "camera", "light")


def extract_records(model: mujoco.MjModel, exact_mesh: bool = False) -> dict[str, dict]:
    """element -> {key: {field: value}} for every compared element of a compiled model.

    World poses are taken at qpos0 (the pose the MJCF file describes).
    """
    data = pose_at_qpos0(model)
    body_keys = _body_keys(model)
    mesh_keys = [_name(model, mujoco.mjtObj.mjOBJ_MESH, i) or f"mesh[{i}]"
                 for i in range(model.nmesh)]
    return {
        "option": {"option": option_record(model.opt)},
        "body": body_records(model, data, body_keys),
        "joint": joint_records(model, body_keys),
        "geom": geom_records(model, data, body_keys, mesh_keys),
        "mesh": {key: describe_mesh(model, i, exact_mesh) for i, key in enumerate(mesh_keys)},
        "camera": camera_records(model, data, body_keys),
        "light": light_records(model, data, body_keys),
    }


def pose_at_qpos0(model: mujoco.MjModel) -> mujoco.MjData:
    """MjData with kinematics, centres of mass and camera/light poses computed at qpos0."""
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_camlight(model, data)
    return data


def option_record(opt) -> dict:
    """The compared fields of mjOption."""
    return {
        "timestep": opt.timestep, "gravity": opt.gravity.copy(),
        "integrator": _enum(mujoco.mjtIntegrator(opt.integrator)),
        "cone": _enum(mujoco.mjtCone(opt.cone)), "solver": _enum(mujoco.mjtSolver(opt.solver)),
        "impratio": opt.impratio, "noslip_iterations": int(opt.noslip_iterations),
        "iterations": int(opt.iterations), "tolerance": opt.tolerance, "density": opt.density,
        "viscosity": opt.viscosity, "wind": opt.wind.copy(),
        "disableflags": int(opt.disableflags), "enableflags": int(opt.enableflags)}


def body_records(model: mujoco.MjModel, data: mujoco.MjData, body_keys: list[str]) -> dict:
    """Every body but the world: parent, local and world pose, mass, centre of mass, inertia."""
    records = {}
    for i in range(1, model.nbody):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.body_iquat[i])
        rot = rot.reshape(3, 3)
        records[body_keys[i]] = {
            "parent": body_keys[model.body_parentid[i]], "pos": model.body_pos[i].copy(),
            "quat": model.body_quat[i].copy(), "world_pos": data.xpos[i].copy(),
            "world_quat": data.xquat[i].copy(), "mass": float(model.body_mass[i]),
            "com": model.body_ipos[i].copy(),
            # full inertia tensor in the body frame: principal axes are ill-defined for
            # near-symmetric bodies, the tensor is not
            "inertia": rot @ np.diag(model.body_inertia[i]) @ rot.T}
    return records


def joint_records(model: mujoco.MjModel, body_keys: list[str]) -> dict:
    """Every joint: body, type, anchor, axis, limits and the dof parameters of its first dof."""
    records = {}
    for i, key in _child_keys(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt,
                              model.jnt_bodyid, "joint", body_keys):
        dof = model.jnt_dofadr[i]
        records[key] = {
            "body": body_keys[model.jnt_bodyid[i]],
            "type": _enum(mujoco.mjtJoint(model.jnt_type[i])),
            "pos": model.jnt_pos[i].copy(), "axis": model.jnt_axis[i].copy(),
            "limited": bool(model.jnt_limited[i]), "range": model.jnt_range[i].copy(),
            "stiffness": float(model.jnt_stiffness[i]), "damping": float(model.dof_damping[dof]),
            "armature": float(model.dof_armature[dof]),
            "frictionloss": float(model.dof_frictionloss[dof])}
    return records


def geom_records(model: mujoco.MjModel, data: mujoco.MjData, body_keys: list[str],
                 mesh_keys: list[str]) -> dict:
    """Every geom: body, type, mesh key, size, local and world pose, contact and colour."""
    records = {}
    for i, key in _child_keys(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom,
                              model.geom_bodyid, "geom", body_keys):
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, data.geom_xmat[i])
        is_mesh = model.geom_type[i] == mujoco.mjtGeom.mjGEOM_MESH and model.geom_dataid[i] >= 0
        records[key] = {
            "body": body_keys[model.geom_bodyid[i]],
            "type": _enum(mujoco.mjtGeom(model.geom_type[i])),
            "mesh": mesh_keys[model.geom_dataid[i]] if is_mesh else None,
            "size": model.geom_size[i].copy(), "pos": model.geom_pos[i].copy(),
            "quat": model.geom_quat[i].copy(), "world_pos": data.geom_xpos[i].copy(),
            "world_quat": quat, "friction": model.geom_friction[i].copy(),
            "solref": model.geom_solref[i].copy(), "solimp": model.geom_solimp[i].copy(),
            "contype": int(model.geom_contype[i]), "conaffinity": int(model.geom_conaffinity[i]),
            "condim": int(model.geom_condim[i]), "rgba": model.geom_rgba[i].copy()}
    return records


def camera_records(model: mujoco.MjModel, data: mujoco.MjData, body_keys: list[str]) -> dict:
    """Every camera: body, mode, local and world pose, vertical field of view."""
    records = {}
    for i, key in _child_keys(model, mujoco.mjtObj.mjOBJ_CAMERA, model.ncam,
                              model.cam_bodyid, "camera", body_keys):
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, data.cam_xmat[i])
        records[key] = {
            "body": body_keys[model.cam_bodyid[i]],
            "mode": _enum(mujoco.mjtCamLight(model.cam_mode[i])),
            "pos": model.cam_pos[i].copy(), "quat": model.cam_quat[i].copy(),
            "world_pos": data.cam_xpos[i].copy(), "world_quat": quat,
            "fovy": float(model.cam_fovy[i])}
    return records


def light_records(model: mujoco.MjModel, data: mujoco.MjData, body_keys: list[str]) -> dict:
    """Every light: body, type, local and world position and direction, shadow, colour."""
    records = {}
    for i, key in _child_keys(model, mujoco.mjtObj.mjOBJ_LIGHT, model.nlight,
                              model.light_bodyid, "light", body_keys):
        records[key] = {
            "body": body_keys[model.light_bodyid[i]],
            "type": _enum(mujoco.mjtLightType(model.light_type[i])),
            "pos": model.light_pos[i].copy(), "dir": model.light_dir[i].copy(),
            "world_pos": data.light_xpos[i].copy(), "world_dir": data.light_xdir[i].copy(),
            "castshadow": bool(model.light_castshadow[i]),
            "diffuse": model.light_diffuse[i].copy()}
    return records


def describe_mesh(model: mujoco.MjModel, mesh_id: int, exact_mesh: bool = False) -> dict:
    """Vertex/face counts, volume (m^3, signed tetrahedra), extents and bounds (2, 3) of a
    compiled mesh, in MuJoCo's compiled mesh frame; "hash" (sha256 hex) when exact_mesh."""
    v0, nv = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
    f0, nf = model.mesh_faceadr[mesh_id], model.mesh_facenum[mesh_id]
    verts = np.asarray(model.mesh_vert[v0:v0 + nv], dtype=np.float64)  # (V, 3)
    faces = np.asarray(model.mesh_face[f0:f0 + nf], dtype=np.int64)  # (F, 3), mesh-local ids
    record = {"vertex_count": int(nv), "face_count": int(nf),
              "volume": mesh_volume(verts, faces)}
    if nv:
        bounds = np.stack([verts.min(axis=0), verts.max(axis=0)])
        record["extents"] = bounds[1] - bounds[0]
        record["bounds"] = bounds
    if exact_mesh:
        # +0.0 folds -0.0 into 0.0 so that the hash does not depend on the sign of zero
        rounded = np.round(verts, 7) + 0.0
        digest = hashlib.sha256(rounded.tobytes())
        digest.update(faces.astype(np.int32).tobytes())
        record["hash"] = digest.hexdigest()
    return record


def mesh_volume(verts: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume, m^3, of a closed triangle mesh: sum of signed tetrahedra to the origin.

    verts: (V, 3) float metres; faces: (F, 3) int. Absolute value, so winding does not matter.
    """
    if len(faces) == 0:
        return 0.0
    tri = verts[faces]  # (F, 3 corners, 3 xyz)
    signed = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0
    return abs(float(signed.sum()))


def _enum(value) -> str:
    """MJCF spelling of a MuJoCo enum value: mjtCone.mjCONE_ELLIPTIC -> "elliptic"."""
    return value.name.split("_", 1)[1].lower()


def _name(model: mujoco.MjModel, objtype: mujoco.mjtObj, index: int) -> str | None:
    return mujoco.mj_id2name(model, objtype, index) or None


def _body_keys(model: mujoco.MjModel) -> list[str]:
    keys = ["world"]
    unnamed: dict[int, int] = {}
    for i in range(1, model.nbody):  # parents come before children in MuJoCo's body order
        name = _name(model, mujoco.mjtObj.mjOBJ_BODY, i)
        if name is None:
            parent = model.body_parentid[i]
            k = unnamed.get(parent, 0)
            unnamed[parent] = k + 1
            name = f"{keys[parent]}/body[{k}]"
        keys.append(name)
    return keys


def _child_keys(model, objtype, count, body_ids, label, body_keys) -> list[tuple[int, str]]:
    out, unnamed = [], {}
    for i in range(count):
        name = _name(model, objtype, i)
        if name is None:
            body = int(body_ids[i])
            k = unnamed.get(body, 0)
            unnamed[body] = k + 1
            name = f"{body_keys[body]}/{label}[{k}]"
        out.append((i, name))
    return out
