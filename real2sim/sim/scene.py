"""The object record the sim stage works on (the headless-GL switch is in real2sim/native.py)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from real2sim.types import ObjectGeometry


# Flags the sim stage adds to SceneObject.flags (documented strings):
FLAG_LIFTED = "lifted_out_of_table"  # overlap resolution raised the object out of the table
FLAG_PUSHED = "pushed_apart"  # overlap resolution moved it away from another object
FLAG_UNRESOLVED = "overlap_unresolved"  # penetration above tolerance remained after resolution


@dataclass
class SceneObject:
    """One object to place in the scene.

    name: MJCF body name, `object_00` style.
    table_from_body: (4, 4) pose of the body (box) frame in the table frame, metres.
    geometry: meshes and mass properties in the body frame.
    rgba: visual colour, each channel in [0, 1].
    flags: documented strings carried from earlier stages plus the FLAG_* above.
    overlap_shift_table: (3,) how far overlap resolution moved the body, table frame, metres.
    """

    name: str
    table_from_body: np.ndarray
    geometry: ObjectGeometry
    rgba: tuple[float, float, float, float]
    flags: list[str] = field(default_factory=list)
    overlap_shift_table: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def collision_vertices_table(self) -> np.ndarray:
        """(V, 3) vertices of all collision parts in the table frame, metres."""
        parts = [np.asarray(p.vertices, dtype=float) for p in self.geometry.collision_parts]
        if not parts:
            return np.zeros((0, 3))
        verts_body = np.concatenate(parts, axis=0)
        return verts_body @ self.table_from_body[:3, :3].T + self.table_from_body[:3, 3]


def object_from_mesh(name: str, mesh, table_from_body: np.ndarray, density_kg_m3: float,
                     rgba: tuple[float, float, float, float],
                     collision_parts: list | None = None) -> SceneObject:
    """A SceneObject from one watertight trimesh in its body frame (primitives, golden scenes).

    Mass properties come from the mesh and density; collision_parts default to its convex hull.
    """
    from real2sim.errors import GeometryError
    from real2sim.types import MassProperties

    if not mesh.is_watertight or mesh.volume <= 0:
        raise GeometryError(f"{name}: mesh is not watertight with positive volume "
                            f"(volume {mesh.volume:.3g} m^3); repair it before building a body")
    mesh = mesh.copy()
    mesh.density = density_kg_m3
    mass = MassProperties(mass=float(mesh.mass), volume_m3=float(mesh.volume),
                          com=np.asarray(mesh.center_mass, dtype=float),
                          inertia=np.asarray(mesh.moment_inertia, dtype=float))
    parts = [mesh.convex_hull] if collision_parts is None else list(collision_parts)
    geometry = ObjectGeometry(visual=mesh, collision_parts=parts, mass=mass)
    return SceneObject(name=name, table_from_body=np.asarray(table_from_body, dtype=float),
                       geometry=geometry, rgba=tuple(float(c) for c in rgba))


def _translation(x: float, y: float, z: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = [x, y, z]
    return pose


def example_scene(camera_height_m: float = 0.6):
    """A fixed tabletop of primitives for tests, golden files and demos.

    Two boxes and a cylinder resting on a 0.6 x 0.6 m table (top at z = 0), seen by a 320 x 240
    camera `camera_height_m` above the origin looking straight down (OpenCV axes: x = table x,
    y = table -y). Returns (TablePlane, [SceneObject], CameraIntrinsics, table_from_cam (4, 4)).
    """
    import trimesh

    from real2sim.types import CameraIntrinsics, TablePlane

    objects = [
        object_from_mesh("object_00", trimesh.creation.box((0.06, 0.06, 0.06)),
                         _translation(-0.1, 0.0, 0.03), 500.0, (0.8, 0.2, 0.2, 1.0)),
        object_from_mesh("object_01", trimesh.creation.box((0.05, 0.08, 0.04)),
                         _translation(0.1, 0.0, 0.02), 700.0, (0.2, 0.8, 0.2, 1.0)),
        object_from_mesh("object_02", trimesh.creation.cylinder(0.03, 0.1, sections=24),
                         _translation(0.0, 0.1, 0.05), 300.0, (0.2, 0.2, 0.8, 1.0)),
    ]
    table_from_cam = _translation(0.0, 0.0, camera_height_m)
    table_from_cam[:3, :3] = np.diag([1.0, -1.0, -1.0])
    table = TablePlane(table_from_cam=table_from_cam, extent_table=(-0.3, 0.3, -0.3, 0.3),
                       plane_cam=np.array([0.0, 0.0, -1.0, camera_height_m]), inlier_count=1000)
    intrinsics = CameraIntrinsics(fx=300.0, fy=300.0, cx=159.5, cy=119.5, width=320, height=240)
    return table, objects, intrinsics, table_from_cam
