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
    friction: sliding friction of its collision geoms, or None for SceneConfig.friction.
    base_part: a thin convex prism (body frame) on the table at the observed footprint
        (sim/support.py), or None.
    pads: support pads, thin convex prisms (body frame, collision only, no mass) that widen its
        top under an object resting on it (sim/pads.py).
    support: what it rests on: ["table"], object names, static part names; [] when unknown.
    touching: bodies it touches sideways (it may lean on them), sim/support.py.
    repair_table: (translation m, rotation deg) of the bounded repair from the photographed
        pose (sim/repair.py); (0, 0) when not repaired.
    """

    name: str
    table_from_body: np.ndarray
    geometry: ObjectGeometry
    rgba: tuple[float, float, float, float]
    flags: list[str] = field(default_factory=list)
    overlap_shift_table: np.ndarray = field(default_factory=lambda: np.zeros(3))
    friction: float | None = None
    base_part: object | None = None
    pads: list = field(default_factory=list)
    support: list[str] = field(default_factory=list)
    touching: list[str] = field(default_factory=list)
    repair_table: tuple[float, float] = (0.0, 0.0)

    def collision_vertices_table(self, with_base: bool = True) -> np.ndarray:
        """(V, 3) vertices of all collision parts (and the footprint base unless with_base is
        False) in the table frame, metres."""
        parts = [np.asarray(p.vertices, dtype=float) for p in self.geometry.collision_parts]
        if with_base and self.base_part is not None:
            parts.append(np.asarray(self.base_part.vertices, dtype=float))
        if with_base:
            parts.extend(np.asarray(pad.vertices, dtype=float) for pad in self.pads)
        if not parts:
            return np.zeros((0, 3))
        verts_body = np.concatenate(parts, axis=0)
        return transform_points(self.table_from_body, verts_body)

