"""The object record the sim stage works on (the headless-GL switch is in real2sim/native.py)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from real2sim.transforms import transform_points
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
        return transform_points(self.table_from_body, verts_body)

