"""How well the written scene reproduces the photo: depth error from input_camera, and how far
the observed object points lie from each object's collision geometry.
"""
from __future__ import annotations


from pathlib import Path

import mujoco
import numpy as np
import trimesh

from real2sim.errors import SimulationError
from real2sim.geometry.primitives import primitive_mesh
from real2sim.sim.raycast import COLLISION_GROUP, far_clip_m
from real2sim.sim.render import InputViews, render_input_views
from real2sim.types import CameraIntrinsics, CollisionPrimitive

FAR_FRACTION = 0.999  # rendered depth beyond this share of the far clip saw nothing
_PRIMITIVE_KINDS = {int(mujoco.mjtGeom.mjGEOM_BOX): "box", int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
                    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
                    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule"}
MAX_POINTS_PER_OBJECT = 4000  # larger clouds are strided down: proximity queries cost O(N F)


def collision_mesh_scene(model: mujoco.MjModel, data: mujoco.MjData,
                         body_name: str) -> list[trimesh.Trimesh]:
    """The body's collision geoms (group 3: meshes and primitives) as trimeshes in the scene
    frame (MJCF world).

    Uses the compiled meshes and geom poses (MuJoCo re-centres mesh vertices and compensates
    in the geom pose, so both are needed).
    """
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body_name)
    if body < 0:
        raise SimulationError(f"body '{body_name}' is not in the scene; bodies are "
                              f"{[model.body(i).name for i in range(model.nbody)]}")
    parts = []
    for g in np.flatnonzero(model.geom_bodyid == body):
        mesh_id = int(model.geom_dataid[g])
        kind = _PRIMITIVE_KINDS.get(int(model.geom_type[g]))
        if model.geom_group[g] != COLLISION_GROUP or (kind is None and (
                model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or mesh_id < 0)):
            continue
        if kind is not None:  # a primitive: its triangle mesh in the geom frame
            local = primitive_mesh(CollisionPrimitive(kind, model.geom_size[g].copy(), np.zeros(3),
                                                      np.eye(3), 0.0, 0.0, True))
            verts_geom, faces = np.asarray(local.vertices), np.asarray(local.faces)
        else:
            v0, nv = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
            f0, nf = model.mesh_faceadr[mesh_id], model.mesh_facenum[mesh_id]
            verts_geom = model.mesh_vert[v0:v0 + nv].astype(float)  # (V, 3)
            faces = model.mesh_face[f0:f0 + nf].astype(np.int64)  # (F, 3)
        rotation = data.geom_xmat[g].reshape(3, 3)
        verts_scene = verts_geom @ rotation.T + data.geom_xpos[g]
        parts.append(trimesh.Trimesh(verts_scene, faces, process=False))
    return parts


def distance_to_parts(points_scene: np.ndarray, parts: list[trimesh.Trimesh]) -> np.ndarray:
    """(N,) distance of each point to the surface of the union of convex `parts`, metres.

    Outside every part: the nearest part's surface distance. Inside some part: the largest
    depth inside any part (a lower bound on the distance to the union's surface; exact when
    parts do not overlap), since an observed surface point inside the shape is an error too.
    """
    points_scene = np.asarray(points_scene, dtype=float).reshape(-1, 3)
    if not len(points_scene) or not parts:
        return np.zeros(0) if not len(points_scene) else np.full(len(points_scene), np.inf)
    from real2sim.native import load_open3d, raycasting_scene
    # ray-casting distances: ~100x faster than trimesh's proximity
    query = load_open3d().core.Tensor(points_scene.astype(np.float32))
    signed = []
    for part in parts:
        scene = raycasting_scene([part])
        signed.append(-scene.compute_signed_distance(query).numpy())  # open3d: negative inside
    signed = np.stack(signed).astype(float)  # (P, N), positive inside
    inside = signed.max(axis=0)  # > 0 inside some part
    outside = np.abs(signed).min(axis=0)
    return np.where(inside > 0, inside, outside)


def measure_fidelity(xml_path: str | Path, input_depth_m: np.ndarray,
                     intrinsics: CameraIntrinsics,
                     points_scene_per_object: list[np.ndarray] | dict[str, np.ndarray],
                     camera: str = "input_camera") -> dict:
    """Fidelity numbers of the scene in `xml_path` against the input photo.

    input_depth_m: (H, W) float metres, 0 = invalid; rendered at the intrinsics' size.
    points_scene_per_object: observed points (N_k, 3) per object in the scene frame (MJCF world),
        either a list (entry k is body object_{k:02d}) or a dict body name -> points.
    Clouds above MAX_POINTS_PER_OBJECT points are strided down (every k-th point).
    depth_mae_m compares pixels valid in the input that see the table or an object in the
    render (the floor is left out).
    Returns {"depth_mae_m", "depth_valid_pixels", "point_to_collision_mean_m",
    "point_to_collision_p95_m", "per_object": {name: {"mean_m", "p95_m", "points"}}};
    values are None where nothing could be compared.
    """
    depth_in = np.asarray(input_depth_m, dtype=np.float32)
    if depth_in.shape != (intrinsics.height, intrinsics.width):
        raise SimulationError(f"input depth is {depth_in.shape} but the intrinsics say "
                              f"{(intrinsics.height, intrinsics.width)}; pass matching inputs")
    views = render_input_views(xml_path, intrinsics.width, intrinsics.height, color=False,
                               camera=camera)
    return fidelity_of_views(views, depth_in, points_scene_per_object)


def fidelity_of_views(views: InputViews, input_depth_m: np.ndarray,
                      points_scene_per_object: list[np.ndarray] | dict[str, np.ndarray]
                      ) -> dict:
    """measure_fidelity's numbers from a scene already rendered (render_input_views at the
    input depth's size)."""
    model, data = views.model, views.data
    depth_in = np.asarray(input_depth_m, dtype=np.float32)
    depth_render = views.depth_m
    if depth_render is None or depth_render.shape != depth_in.shape:
        raise SimulationError(f"fidelity needs the depth rendered at the input's size "
                              f"{depth_in.shape}; got "
                              f"{None if depth_render is None else depth_render.shape}")
    far_m = far_clip_m(model)
    valid = (depth_in > 0) & np.isfinite(depth_in) & (depth_render < FAR_FRACTION * far_m)
    mae = float(np.abs(depth_render[valid] - depth_in[valid]).mean()) if valid.any() else None

    if isinstance(points_scene_per_object, dict):
        named = dict(sorted(points_scene_per_object.items()))
    else:
        named = {f"object_{k:02d}": pts for k, pts in enumerate(points_scene_per_object)}
    per_object, all_dist = {}, []
    for name, points in named.items():
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        stride = max(1, -(-len(points) // MAX_POINTS_PER_OBJECT))  # ceil: deterministic subset
        dist = distance_to_parts(points[::stride], collision_mesh_scene(model, data, name))
        all_dist.append(dist)
        per_object[name] = {"mean_m": float(dist.mean()) if len(dist) else None,
                            "p95_m": float(np.percentile(dist, 95)) if len(dist) else None,
                            "points": int(len(dist))}
    dist = np.concatenate(all_dist) if all_dist else np.zeros(0)
    return {
        "depth_mae_m": mae,
        "depth_valid_pixels": int(valid.sum()),
        "point_to_collision_mean_m": float(dist.mean()) if len(dist) else None,
        "point_to_collision_p95_m": float(np.percentile(dist, 95)) if len(dist) else None,
        "per_object": per_object,
    }
