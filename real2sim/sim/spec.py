"""Build the MuJoCo scene with MjSpec: table box, floor, lights, input camera, one free body per
object with visual and collision meshes and an explicit inertial.

Conventions (mujoco_menagerie): default class `visual` (group 2, no contacts, density 0 so a
visual mesh never adds mass) and `collision` (group 3, carries the friction). Mesh files live
in `meshdir` next to scene.xml; their bytes travel in `spec.assets` until write_scene puts them
on disk, so a spec compiles in memory before anything is written.
"""
from __future__ import annotations


import math

from typing import Sequence

import mujoco
import numpy as np
import trimesh

from real2sim.config import SceneConfig
from real2sim.errors import ConfigError, SimulationError
from real2sim.sim.quaternions import quat_from_matrix
from real2sim.sim.scene import SceneObject
from real2sim.transforms import transform_points
from real2sim.types import CameraIntrinsics, StaticPart, TablePlane

TABLE_MARGIN_M = 0.05  # the table box reaches this far past the observed table and objects
DEFAULT_TABLE_HALF_M = 0.5  # half size of the table when the observed extent is unusable
FLOOR_Z_M = -0.75  # floor plane height in the table frame: a typical table is 0.75 m tall
TABLE_RGBA = (0.62, 0.50, 0.38, 1.0)  # light wood; fixed so renders are reproducible
FLOOR_RGBA = (0.35, 0.35, 0.38, 1.0)
STATIC_RGBA = (0.55, 0.55, 0.58, 1.0)  # static background parts (bin walls ...)
PIXEL_PITCH_M = 1e-5  # nominal sensor pixel size: MuJoCo needs a sensor size for intrinsics
MIN_OFFSCREEN_PX = 640  # offscreen framebuffer is at least MuJoCo's default size
# Rotation taking OpenCV camera axes (x right, y down, z forward) to MuJoCo camera axes
# (x right, y up, looking along -z): 180 degrees about x.
MJCAM_FROM_CVCAM = np.diag([1.0, -1.0, -1.0])

_INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER,
                "rk4": mujoco.mjtIntegrator.mjINT_RK4,
                "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
_PRIMITIVE_TYPES = {"box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
                    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE}
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}


def format_obj(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """Wavefront OBJ text of a triangle mesh, one fixed float format, 1-based faces, no comments.

    vertices: (V, 3) float metres. faces: (F, 3) int, 0-based indices into vertices.
    """
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    # Round first so -0.0000001 and 0.0 print the same ("-0.000000" would differ by platform).
    vertices = np.round(vertices, 6) + 0.0
    # one % over the whole array: a third of the time of a format per row, the same text
    text = ("v %.6f %.6f %.6f\n" * len(vertices)) % tuple(vertices.ravel().tolist())
    text += ("f %d %d %d\n" * len(faces)) % tuple((faces + 1).ravel().tolist())
    return (text or "\n").encode("ascii")


def new_scene_spec(cfg: SceneConfig, meshdir: str = "meshes") -> mujoco.MjSpec:
    """An empty spec with our compiler settings, physics options and the two default classes."""
    if cfg.integrator not in _INTEGRATORS:
        raise ConfigError(f"scene.integrator: unknown integrator '{cfg.integrator}'; "
                          f"valid: {', '.join(sorted(_INTEGRATORS))}")
    if cfg.cone not in _CONES:
        raise ConfigError(f"scene.cone: unknown cone '{cfg.cone}'; valid: {', '.join(sorted(_CONES))}")
    spec = mujoco.MjSpec()
    spec.modelname = "real2sim_scene"
    spec.compiler.meshdir = meshdir
    spec.compiler.degree = False
    # Inertials come from our watertight meshes and density; MuJoCo must not recompute them
    # from the (convex, overlapping) collision parts.
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = cfg.timestep_s
    spec.option.integrator = _INTEGRATORS[cfg.integrator]
    spec.option.cone = _CONES[cfg.cone]
    spec.option.impratio = cfg.impratio
    spec.option.noslip_iterations = cfg.noslip_iterations
    visual = spec.add_default("visual", spec.default)
    visual.geom.group = 2
    visual.geom.contype = 0
    visual.geom.conaffinity = 0
    visual.geom.density = 0.0
    collision = spec.add_default("collision", spec.default)
    collision.geom.group = 3
    # Torsional and rolling friction keep MuJoCo's defaults; only sliding friction is ours.
    collision.geom.friction = [cfg.friction, 0.005, 0.0001]
    return spec


# Static parts' hulls go unchanged into every collision model a build makes (a bin scene:
# ~2,000 hulls in 24 models, 8 s of trimesh hulling), so their OBJ text is memoised.
_HULL_OBJ: dict[bytes, bytes] = {}
HULL_OBJ_MEMO_SIZE = 8192


def hull_obj(vertices: np.ndarray) -> bytes:
    """format_obj of the convex hull of (V, 3) vertices (metres), memoised by their bytes."""
    points = np.ascontiguousarray(vertices, dtype=float).reshape(-1, 3)
    key = points.tobytes()
    text = _HULL_OBJ.get(key)
    if text is None:
        hull = trimesh.convex.convex_hull(points)
        text = format_obj(hull.vertices, hull.faces)
        if len(_HULL_OBJ) >= HULL_OBJ_MEMO_SIZE:
            _HULL_OBJ.clear()
        _HULL_OBJ[key] = text
    return text


def _add_mesh(spec: mujoco.MjSpec, name: str, mesh) -> None:
    spec.assets[f"{name}.obj"] = format_obj(mesh.vertices, mesh.faces)
    spec.add_mesh(name=name, file=f"{name}.obj")


def _table_box(table: TablePlane, objects: list[SceneObject],
               thickness_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre (3,) and half sizes (3,) of the table box in the table frame (top at z = 0)."""
    xmin, xmax, ymin, ymax = (float(v) for v in table.extent_table)
    if not all(np.isfinite([xmin, xmax, ymin, ymax])) or xmin > xmax or ymin > ymax:
        xmin, xmax, ymin, ymax = -DEFAULT_TABLE_HALF_M, DEFAULT_TABLE_HALF_M, \
            -DEFAULT_TABLE_HALF_M, DEFAULT_TABLE_HALF_M  # no usable extent: a 1 m table
    for obj in objects:
        verts = obj.collision_vertices_table()
        if len(verts):  # an object hanging over the observed edge still stands on the table
            xmin, xmax = min(xmin, verts[:, 0].min()), max(xmax, verts[:, 0].max())
            ymin, ymax = min(ymin, verts[:, 1].min()), max(ymax, verts[:, 1].max())
    lo = np.array([xmin, ymin]) - TABLE_MARGIN_M
    hi = np.array([xmax, ymax]) + TABLE_MARGIN_M
    centre = np.array([*(lo + hi) / 2, -thickness_m / 2])
    half = np.array([*(hi - lo) / 2, thickness_m / 2])
    return centre, half


def add_table(spec: mujoco.MjSpec, table: TablePlane, objects: list[SceneObject],
              cfg: SceneConfig, scene_from_table: np.ndarray) -> None:
    """Static table box (visual + collision geoms) whose top face is the table frame's z = 0."""
    if cfg.table_thickness_m <= 0:
        raise ConfigError(f"scene.table_thickness_m = {cfg.table_thickness_m}: must be > 0")
    centre, half = _table_box(table, objects, cfg.table_thickness_m)
    pos = transform_points(scene_from_table, centre)
    quat = quat_from_matrix(scene_from_table[:3, :3])
    box = mujoco.mjtGeom.mjGEOM_BOX
    spec.worldbody.add_geom(spec.find_default("visual"), name="table_visual", type=box,
                            size=half, pos=pos, quat=quat, rgba=TABLE_RGBA)
    spec.worldbody.add_geom(spec.find_default("collision"), name="table_collision", type=box,
                            size=half, pos=pos, quat=quat)


def add_static_parts(spec: mujoco.MjSpec, statics: Sequence[StaticPart],
                     scene_from_table: np.ndarray) -> None:
    """Each StaticPart as worldbody geoms (no body, no joint: fixed like the table): per
    convex part `<name>_collision_NN` (class collision) and `<name>_visual_NN` (class
    visual), meshes of the part's convex hull in the scene frame."""
    for part in statics:
        for k, hull_table in enumerate(part.hulls_table):
            text = hull_obj(transform_points(scene_from_table, hull_table))
            for kind in ("collision", "visual"):
                name = f"{part.name}_{kind}_{k:02d}"
                spec.assets[f"{name}.obj"] = text
                spec.add_mesh(name=name, file=f"{name}.obj")
                extra = {"rgba": list(STATIC_RGBA)} if kind == "visual" else {}
                spec.worldbody.add_geom(spec.find_default(kind), name=name,
                                        type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, **extra)


def physical_inertia(inertia: np.ndarray) -> np.ndarray:
    """inertia (3, 3) with its diagonal raised just enough that the principal moments satisfy
    A + B >= C by a margin of 1e-6 of their sum, which MuJoCo's compiler demands; unchanged
    when they do. A flat body's moments meet the bound with equality, so float noise in the
    mass properties of thin cut pieces broke it (held-out stack 77, a book: the scene did
    not load)."""
    moments = np.linalg.eigvalsh(inertia)  # ascending
    slack = moments[0] + moments[1] - moments[2] - 1e-6 * moments.sum()
    if slack >= 0.0:
        return inertia
    return inertia - slack * np.eye(3)


def add_object_body(spec: mujoco.MjSpec, obj: SceneObject, scene_from_table: np.ndarray,
                    with_visual: bool = True) -> mujoco.MjsBody:
    """A free body `obj.name` with its visual mesh geom, collision geoms (a primitive or convex
    hulls, and a footprint base) and its explicit inertial."""
    scene_from_body = scene_from_table @ obj.table_from_body
    body = spec.worldbody.add_body(name=obj.name, pos=scene_from_body[:3, 3],
                                   quat=quat_from_matrix(scene_from_body[:3, :3]))
    body.add_freejoint(name=f"{obj.name}_free")
    mass = obj.geometry.mass
    if not (mass.mass > 0 and np.all(np.isfinite(mass.inertia))):
        raise SimulationError(f"{obj.name}: mass {mass.mass} kg or its inertia is not positive "
                              "and finite; rebuild the object's geometry (watertight mesh)")
    inertia = physical_inertia(np.asarray(mass.inertia, dtype=float))
    body.explicitinertial = True
    body.mass = float(mass.mass)
    # Round away float noise (1e-19 m) so the XML is readable; 1 nm is far below any tolerance.
    body.ipos = np.round(np.asarray(mass.com, dtype=float), 9) + 0.0
    body.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2],
                        inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    if with_visual:
        _add_mesh(spec, f"{obj.name}_visual", obj.geometry.visual)
        body.add_geom(spec.find_default("visual"), name=f"{obj.name}_visual",
                      type=mujoco.mjtGeom.mjGEOM_MESH,
                      meshname=f"{obj.name}_visual", rgba=list(obj.rgba))
    _add_collision_geoms(spec, body, obj)
    return body


def _add_collision_geoms(spec: mujoco.MjSpec, body: mujoco.MjsBody, obj: SceneObject) -> None:
    """The object's primitive (`<name>_collision`) or its hulls (`<name>_collision_NN`), plus
    its footprint base (`<name>_base`) and support pads (`<name>_pad_NN`) when it has them;
    per-object friction when set."""
    collision = spec.find_default("collision")
    friction = {} if obj.friction is None else {
        "friction": [obj.friction, *collision.geom.friction[1:]]}
    primitive = obj.geometry.primitive
    if primitive is not None:
        body.add_geom(collision, name=f"{obj.name}_collision", type=_PRIMITIVE_TYPES[primitive.kind],
                      size=np.asarray(primitive.size, dtype=float),
                      pos=np.asarray(primitive.pos_body, dtype=float),
                      quat=quat_from_matrix(np.asarray(primitive.rotation_body, dtype=float)),
                      **friction)
    elif not obj.geometry.collision_parts:
        raise SimulationError(f"{obj.name}: no collision parts; the convex decomposition "
                              "produced nothing, check the object's mesh")
    else:
        for k, part in enumerate(obj.geometry.collision_parts):
            name = f"{obj.name}_collision_{k:02d}"
            _add_mesh(spec, name, part)
            body.add_geom(collision, name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name,
                          **friction)
    if obj.base_part is not None:
        _add_mesh(spec, f"{obj.name}_base", obj.base_part)
        # The base carries no mass: the inertial comes from the collision geometry above.
        body.add_geom(collision, name=f"{obj.name}_base", type=mujoco.mjtGeom.mjGEOM_MESH,
                      meshname=f"{obj.name}_base", density=0.0, **friction)
    for k, pad in enumerate(obj.pads):  # massless too (sim/pads.py)
        name = f"{obj.name}_pad_{k:02d}"
        _add_mesh(spec, name, pad)
        body.add_geom(collision, name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name,
                      density=0.0, **friction)


def add_input_camera(spec: mujoco.MjSpec, intrinsics: CameraIntrinsics,
                     scene_from_cam: np.ndarray) -> None:
    """Camera `input_camera` at the photo's pose (scene_from_cam (4, 4)) with its pinhole
    intrinsics.

    MuJoCo's principal point is an offset from the image centre whose sign is opposite to
    OpenCV's (measured: a positive offset moves the image content left/up), hence the minus.
    """
    pose = np.asarray(scene_from_cam, dtype=float)
    width, height = intrinsics.width, intrinsics.height
    cam = spec.worldbody.add_camera(name="input_camera", pos=pose[:3, 3],
                                    quat=quat_from_matrix(pose[:3, :3] @ MJCAM_FROM_CVCAM))
    cam.resolution = [width, height]
    cam.sensor_size = [width * PIXEL_PITCH_M, height * PIXEL_PITCH_M]
    cam.focal_pixel = [intrinsics.fx, intrinsics.fy]
    cam.principal_pixel = [(width - 1) / 2 - intrinsics.cx, (height - 1) / 2 - intrinsics.cy]
    # MuJoCo derives fovy from the intrinsics (and to_xml omits it); set the same value so
    # the spec's own fovy field is not a stale default.
    cam.fovy = math.degrees(2 * math.atan(height / (2 * intrinsics.fy)))
    glob = spec.visual.global_
    glob.offwidth = max(MIN_OFFSCREEN_PX, width)
    glob.offheight = max(MIN_OFFSCREEN_PX, height)


def add_floor_and_lights(spec: mujoco.MjSpec, scene_from_table: np.ndarray) -> None:
    """A floor plane under the table and two fixed lights above it."""
    rot = scene_from_table[:3, :3]
    origin = scene_from_table[:3, 3]
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                            pos=rot @ np.array([0, 0, FLOOR_Z_M]) + origin,
                            quat=quat_from_matrix(rot), rgba=FLOOR_RGBA)
    for name, offset in (("key_light", [0.0, 0.0, 1.5]), ("fill_light", [-1.0, -1.0, 1.0])):
        offset_scene = rot @ np.asarray(offset)
        # Both lights aim at the table-frame origin; only the key light casts shadows.
        spec.worldbody.add_light(name=name, pos=offset_scene + origin,
                                 dir=-offset_scene / np.linalg.norm(offset_scene),
                                 diffuse=[0.5, 0.5, 0.5] if name == "key_light" else [0.25] * 3,
                                 specular=[0.1, 0.1, 0.1],
                                 castshadow=name == "key_light")


def build_spec(table: TablePlane, objects: list[SceneObject], intrinsics: CameraIntrinsics,
               table_from_cam: np.ndarray, cfg: SceneConfig,
               scene_from_table: np.ndarray | None = None,
               meshdir: str = "meshes", statics: Sequence[StaticPart] = ()) -> mujoco.MjSpec:
    """The full scene as an MjSpec (compiles in memory; write it with write_scene).

    statics: background that holds objects up (bin walls, a wall), written as static
    collision geometry (add_static_parts).

    table_from_cam: (4, 4) camera pose in the table frame (TablePlane.table_from_cam).
    scene_from_table: (4, 4) pose of the table frame in the scene frame, the MJCF world (e.g. a
        robot base frame from --extrinsics); None means the table frame is the scene frame.
    Object poses are in the table frame; every pose is transformed, no <frame> wrapper, so
    free-body qpos equal scene-frame poses.
    """
    scene_from_table = np.eye(4) if scene_from_table is None else np.asarray(scene_from_table,
                                                                             dtype=float)
    names = [obj.name for obj in objects]
    if len(set(names)) != len(names):
        raise SimulationError(f"object names are not unique: {names}; name them object_00, ...")
    spec = new_scene_spec(cfg, meshdir)
    add_floor_and_lights(spec, scene_from_table)
    add_table(spec, table, objects, cfg, scene_from_table)
    add_input_camera(spec, intrinsics, scene_from_table @ np.asarray(table_from_cam, dtype=float))
    add_static_parts(spec, statics, scene_from_table)
    for obj in objects:
        add_object_body(spec, obj, scene_from_table)
    return spec


def compile_spec(spec: mujoco.MjSpec, where: str = "scene") -> mujoco.MjModel:
    """spec.compile() with MuJoCo's message wrapped in SimulationError."""
    try:
        return spec.compile()
    except ValueError as exc:
        raise SimulationError(f"{where}: MuJoCo could not compile the scene: {exc}") from None
