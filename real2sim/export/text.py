"""What the URDF and SDF writers share: one float format, roll-pitch-yaw angles, mesh files.

Same scene, same bytes: floats print with 9 significant digits and anything below 1e-12
(float noise like 1e-17 m, far below any inertia a real object has) as 0; mesh files are written in sorted order as fixed-format
OBJ (sim/spec.format_obj).
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

from real2sim.export.scene import ExportScene, Shape, rotation_from_quat
from real2sim.io.atomic import atomic_write_bytes
from real2sim.sim.spec import format_obj

MESH_DIR = "meshes"
# MuJoCo's plane of size 0 is infinite; formats that need a size get this half extent.
INFINITE_PLANE_HALF_M = 50.0
# Formats without a capsule get its convex hull with this many segments around the axis.
CAPSULE_SEGMENTS = 24
ZERO_BELOW = 1e-12


def fmt(value: float) -> str:
    """One float, the same text for the same value on every platform."""
    value = float(value)
    if abs(value) < ZERO_BELOW:
        return "0"
    return f"{value:.9g}"


def fmt_vec(values) -> str:
    return " ".join(fmt(v) for v in np.asarray(values, dtype=float).reshape(-1))


def rpy_from_quat(quat: np.ndarray) -> np.ndarray:
    """(3,) roll, pitch, yaw (radians) of a (4,) wxyz quaternion, the URDF/SDF convention:
    R = Rz(yaw) @ Ry(pitch) @ Rx(roll) (fixed axes x, then y, then z)."""
    rotation = rotation_from_quat(quat)
    pitch = math.asin(max(-1.0, min(1.0, -rotation[2, 0])))
    if abs(rotation[2, 0]) < 1.0 - 1e-12:
        roll = math.atan2(rotation[2, 1], rotation[2, 2])
        yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    else:  # gimbal lock: only roll - yaw (or roll + yaw) is defined; put it all in roll
        roll, yaw = math.atan2(-rotation[1, 2], rotation[1, 1]), 0.0
    return np.array([roll, pitch, yaw])


def pose_text(pos: np.ndarray, quat: np.ndarray) -> tuple[str, str]:
    """(xyz, rpy) strings of a pose."""
    return fmt_vec(pos), fmt_vec(rpy_from_quat(quat))


def plane_half_extents(shape: Shape) -> tuple[float, float]:
    """Half extents of a plane shape (MuJoCo's size 0 means infinite)."""
    return tuple(float(s) if s > 0 else INFINITE_PLANE_HALF_M for s in shape.size[:2])


def capsule_hull(shape: Shape) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) vertices and (F, 3) faces of a capsule shape as a convex mesh (shape frame,
    axis z), all vertices on the capsule's surface."""
    radius, half_length = float(shape.size[0]), float(shape.size[1])
    mesh = trimesh.creation.capsule(height=2.0 * half_length, radius=radius,
                                    count=[CAPSULE_SEGMENTS, CAPSULE_SEGMENTS])
    hull = trimesh.convex.convex_hull(mesh.vertices)
    return np.asarray(hull.vertices, dtype=float), np.asarray(hull.faces, dtype=np.int64)


def write_meshes(scene: ExportScene, out_dir: Path, capsules_as_meshes: bool) -> dict[str, str]:
    """Write OUT/meshes/<shape>.obj for every mesh shape (and every capsule when the format has
    none); returns {shape name: relative path} for the writer's references."""
    files: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for link in scene.links:
        for shape in link.colliders + link.visuals:
            if shape.kind == "mesh":
                files[shape.name] = (shape.vertices, shape.faces)
            elif shape.kind == "capsule" and capsules_as_meshes:
                files[shape.name] = capsule_hull(shape)
    if not files:
        return {}
    (out_dir / MESH_DIR).mkdir(parents=True, exist_ok=True)
    paths = {}
    for name in sorted(files):
        relative = f"{MESH_DIR}/{name}.obj"
        atomic_write_bytes(out_dir / relative, format_obj(*files[name]))
        paths[name] = relative
    return paths


def xml_bytes(root: ET.Element) -> bytes:
    """Indented XML with a declaration, UTF-8, newline at the end."""
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"
