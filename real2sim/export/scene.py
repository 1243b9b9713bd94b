"""A written scene folder, read into a simulator-neutral description for the exporters.

The source of truth is what MuJoCo simulates: scene.xml is compiled with MuJoCo and every pose,
mass, inertia and shape is taken from the compiled model, so the exports agree with the MJCF
by construction. Two consequences of compiling:
- MuJoCo moves each mesh into its own inertial frame; `geom_pos`/`geom_quat` and `mesh_vert`
  are read together, so a shape's vertices in the link frame are exactly MuJoCo's.
- MuJoCo collides with the convex hull of every mesh; collision meshes are exported as that
  hull (visual meshes as they are).

Links: one per free body (`object_00`, ...), and the worldbody's geoms grouped by name into
fixed links (`table` from table_visual/table_collision, `static_00` from static_00_*, `floor`).
All poses are in the scene frame (MuJoCo's world, docs/architecture.md).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import trimesh

from real2sim.errors import InputFileError, SimulationError

SCENE_FILE = "scene.xml"

_KINDS = {mujoco.mjtGeom.mjGEOM_PLANE: "plane", mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
          mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule", mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
          mujoco.mjtGeom.mjGEOM_BOX: "box", mujoco.mjtGeom.mjGEOM_MESH: "mesh"}
# table_collision -> table, static_00_visual_01 -> static_00: the fixed link a world geom joins.
_ROLE_SUFFIX = re.compile(r"_(collision|visual)(_\d+)?$")


@dataclass(frozen=True)
class Shape:
    """One geom: a collider (it has contacts in MuJoCo) or a visual (contype = conaffinity = 0).

    kind: "box" | "sphere" | "cylinder" | "capsule" | "plane" | "mesh".
    size: (3,) MuJoCo geom size, metres: box half extents; sphere radius; cylinder/capsule
        radius and half length along the shape's z (capsule: of its cylinder part).
    pos: (3,) shape origin in the link frame, metres. quat: (4,) wxyz, shape axes in the link
        frame.
    vertices: (V, 3) float, shape frame, metres, and faces: (F, 3) int, for kind "mesh"
        (a collider's convex hull, outward faces); empty otherwise.
    friction: sliding friction coefficient (MuJoCo's first friction entry).
    rgba: (4,) colour in [0, 1].
    """

    name: str
    kind: str
    size: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    friction: float
    rgba: np.ndarray


@dataclass(frozen=True)
class Link:
    """A rigid body of the export: a free object, or a fixed part of the scene.

    pos: (3,) link origin in the scene frame, metres; quat: (4,) wxyz link axes in the scene
        frame (identity for the worldbody's groups, whose shapes carry their own poses).
    fixed: True for the table, static parts and the floor (no joint, never moves).
    mass: kg (0 for fixed links). com: (3,) centre of mass, link frame, metres.
    inertia_quat: (4,) wxyz principal axes in the link frame; principal_inertia: (3,) kg m^2
        about those axes through the centre of mass (MuJoCo's body_iquat, body_inertia).
    """

    name: str
    pos: np.ndarray
    quat: np.ndarray
    fixed: bool
    mass: float
    com: np.ndarray
    inertia_quat: np.ndarray
    principal_inertia: np.ndarray
    colliders: tuple[Shape, ...]
    visuals: tuple[Shape, ...]


@dataclass(frozen=True)
class ExportScene:
    """A scene ready to write: links in a fixed order (fixed ones first, then objects by
    name), gravity (3,) m/s^2 in the scene frame, MuJoCo's timestep in seconds."""

    name: str
    links: tuple[Link, ...]
    gravity: np.ndarray
    timestep: float
    source: str  # the scene.xml it came from, as given (for messages, never written)


def resolve_scene_dir(path: str | Path) -> Path:
    """scene.xml of a scene folder (or the MJCF file itself); InputFileError when missing."""
    path = Path(path)
    if path.is_file():
        return path
    if not path.exists():
        raise InputFileError(f"{path}: no such scene folder; pass a folder written by "
                             "`real2sim build` (it holds scene.xml)")
    xml = path / SCENE_FILE
    if not xml.is_file():
        raise InputFileError(f"{path}: folder has no {SCENE_FILE}; pass a folder written by "
                             "`real2sim build`")
    return xml


def read_scene(path: str | Path) -> ExportScene:
    """Compile a scene folder's scene.xml with MuJoCo and describe it link by link.

    Accepts our scenes and any MJCF made of free bodies (or joint-less bodies) on the
    worldbody plus worldbody geoms; anything else (hinges, nested bodies, ellipsoids,
    height fields) raises InputFileError naming the element.
    """
    xml = resolve_scene_dir(path)
    try:
        model = mujoco.MjModel.from_xml_path(str(xml))
    except ValueError as exc:
        raise SimulationError(f"{xml}: MuJoCo cannot compile this scene: {exc} -- fix the "
                              "file or rebuild the scene, then export again") from None
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    body_links = [_body_link(model, data, body, xml) for body in range(1, model.nbody)]
    world_links = _world_links(model, xml, {link.name for link in body_links})
    links = sorted(world_links, key=lambda link: link.name) + sorted(body_links,
                                                                     key=lambda link: link.name)
    model_name = model.names.split(b"\0", 1)[0].decode() or "scene"  # <mujoco model=...>
    return ExportScene(name=model_name, links=tuple(links), gravity=model.opt.gravity.copy(),
                       timestep=float(model.opt.timestep), source=str(xml))


def _body_link(model: mujoco.MjModel, data: mujoco.MjData, body: int, xml: Path) -> Link:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body_{body:02d}"
    if model.body_parentid[body] != 0:
        raise InputFileError(f"{xml}: body '{name}' is nested inside another body; export "
                             "writes free or fixed bodies on the worldbody (real2sim scenes): "
                             "move it to the worldbody")
    joints = [int(model.jnt_type[j]) for j in range(model.body_jntadr[body],
                                                    model.body_jntadr[body] + model.body_jntnum[body])]
    if joints not in ([], [int(mujoco.mjtJoint.mjJNT_FREE)]):
        raise InputFileError(f"{xml}: body '{name}' has joints other than one free joint; "
                             "export writes free or fixed bodies only (real2sim scenes): make "
                             "it a free joint or remove the joints")
    fixed = not joints
    shapes = [_shape(model, geom, name, xml) for geom in _geoms_of(model, body)]
    return Link(name=name, pos=data.xpos[body].copy(), quat=data.xquat[body].copy(),
                fixed=fixed, mass=0.0 if fixed else float(model.body_mass[body]),
                com=model.body_ipos[body].copy(), inertia_quat=model.body_iquat[body].copy(),
                principal_inertia=(np.zeros(3) if fixed else model.body_inertia[body].copy()),
                colliders=tuple(s for s, hit in shapes if hit),
                visuals=tuple(s for s, hit in shapes if not hit))


def _world_links(model: mujoco.MjModel, xml: Path, taken: set[str]) -> list[Link]:
    """The worldbody's geoms grouped into fixed links by their name without the role suffix."""
    groups: dict[str, list[tuple[Shape, bool]]] = {}
    for geom in _geoms_of(model, 0):
        shape, collides = _shape(model, geom, "world", xml)
        group = _ROLE_SUFFIX.sub("", shape.name) or shape.name
        if group in taken:
            group = f"{group}_static"
        groups.setdefault(group, []).append((shape, collides))
    return [Link(name=group, pos=np.zeros(3), quat=np.array([1.0, 0.0, 0.0, 0.0]), fixed=True,
                 mass=0.0, com=np.zeros(3), inertia_quat=np.array([1.0, 0.0, 0.0, 0.0]),
                 principal_inertia=np.zeros(3),
                 colliders=tuple(s for s, hit in shapes if hit),
                 visuals=tuple(s for s, hit in shapes if not hit))
            for group, shapes in groups.items()]


def _geoms_of(model: mujoco.MjModel, body: int) -> range:
    start = int(model.body_geomadr[body])
    return range(start, start + int(model.body_geomnum[body])) if start >= 0 else range(0)


def _shape(model: mujoco.MjModel, geom: int, owner: str, xml: Path) -> tuple[Shape, bool]:
    """(Shape, True when it collides) of one compiled geom."""
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"{owner}_geom_{geom:02d}"
    kind = _KINDS.get(int(model.geom_type[geom]))
    if kind is None:
        raise InputFileError(f"{xml}: geom '{name}' is of a type export does not write "
                             f"({mujoco.mjtGeom(int(model.geom_type[geom])).name}); supported: "
                             f"{', '.join(sorted(_KINDS.values()))}")
    collides = bool(model.geom_contype[geom] or model.geom_conaffinity[geom])
    vertices, faces = np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    if kind == "mesh":
        vertices, faces = _mesh_arrays(model, int(model.geom_dataid[geom]), hull=collides)
    rgba = model.geom_rgba[geom]
    if model.geom_matid[geom] >= 0:  # a material's colour wins over the geom's default
        rgba = model.mat_rgba[model.geom_matid[geom]]
    rgba = np.round(rgba.astype(float), 6)  # float32 in MuJoCo: 0.62 not 0.620000005
    return Shape(name=name, kind=kind, size=model.geom_size[geom].copy(),
                 pos=model.geom_pos[geom].copy(), quat=model.geom_quat[geom].copy(),
                 vertices=vertices, faces=faces, friction=float(model.geom_friction[geom][0]),
                 rgba=rgba), collides


def _mesh_arrays(model: mujoco.MjModel, mesh: int, hull: bool) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) vertices and (F, 3) faces of a compiled mesh (its frame after MuJoCo's
    recentring); with hull=True its convex hull, which is what MuJoCo collides with."""
    v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
    f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
    vertices = model.mesh_vert[v0:v0 + nv].astype(float)
    faces = model.mesh_face[f0:f0 + nf].astype(np.int64)
    if not hull:
        return vertices, faces
    graph = int(model.mesh_graphadr[mesh])
    if graph >= 0:  # MuJoCo's own hull (mesh_graph: numvert, numface, edgeadr[], globalid[]):
        # qhull with MuJoCo's tolerances may drop a nearly coplanar point that trimesh keeps
        numvert = int(model.mesh_graph[graph])
        vertices = vertices[model.mesh_graph[graph + 2 + numvert:graph + 2 + 2 * numvert]]
    convex = trimesh.convex.convex_hull(vertices)
    return np.asarray(convex.vertices, dtype=float), np.asarray(convex.faces, dtype=np.int64)


def rotation_from_quat(quat: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a (4,) wxyz quaternion (normalised here)."""
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, np.asarray(quat, dtype=float) / np.linalg.norm(quat))
    return matrix.reshape(3, 3)
