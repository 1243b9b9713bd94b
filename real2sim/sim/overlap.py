"""Remove initial interpenetration: lift objects out of the table, push overlapping objects apart.

Reconstructed boxes often sink a few millimetres into the table or into a neighbour; MuJoCo
would resolve that with a violent first step. We measure penetration with MuJoCo's own
collision (mj_collision on the collision geoms, contact.dist < 0 is penetration depth) so the
result agrees with what the simulator will see, then move whole bodies:
- table: lift along +z by the penetration (the table is static);
- object pair with a mostly horizontal contact normal: push both apart horizontally, half each;
- object pair with a mostly vertical normal (stacked): lift the upper one.
Iterate until every penetration is below cfg.overlap_tolerance_m. Deterministic: MuJoCo's
collision is, and pairs are handled in contact order.
"""
from __future__ import annotations


import dataclasses
from typing import Sequence

import mujoco
import numpy as np

from real2sim.config import SceneConfig
from real2sim.sim.scene import FLAG_LIFTED, FLAG_PUSHED, FLAG_UNRESOLVED, SceneObject
from real2sim.sim.spec import add_object_body, add_table, compile_spec, hull_obj, new_scene_spec
from real2sim.types import TablePlane

MAX_ITERATIONS = 100  # each iteration removes the deepest penetration of every pair
STACKED_MIN_HEIGHT_M = 0.01  # a body lower than this above the table stands on it
FALLBACK_ITERATIONS = 200  # centre-to-centre separation steps when normals did not suffice
FALLBACK_STEP_M = 0.002  # smallest separation step of the fallback
VERTICAL_NORMAL_Z = 0.7  # |n_z| above this (45 deg from horizontal) counts as stacking
# Move a little past zero so the pair stays apart after MuJoCo's solver tolerance; a quarter
# of the tolerance keeps resting contact (no visible gap).
SLACK_FRACTION = 0.25


def add_static_collision(spec: mujoco.MjSpec, statics: Sequence) -> None:
    """Collision-only worldbody geoms (table frame) of static background parts, each with
    `.name` and `.hulls_table` (list of (V, 3) vertex arrays, table frame, metres): named
    `<name>_collision_NN` like the scene's, so contacts can say which part they touch."""
    for part in statics:
        for k, hull_table in enumerate(part.hulls_table):
            name = f"{part.name}_collision_{k:02d}"
            spec.assets[f"{name}.obj"] = hull_obj(hull_table)
            spec.add_mesh(name=name, file=f"{name}.obj")
            spec.worldbody.add_geom(spec.find_default("collision"), name=name,
                                    type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name)


def collision_model(objects: list[SceneObject], table: TablePlane, cfg: SceneConfig,
                    statics: Sequence = (), where: str = "overlap resolution") -> mujoco.MjModel:
    """The table, static parts and objects (free bodies at their poses, collision geoms only)
    in the table frame: the model every placement step queries with mj_collision. where:
    named in a compile error."""
    spec = new_scene_spec(cfg)
    add_table(spec, table, objects, cfg, np.eye(4))
    add_static_collision(spec, statics)  # fixed, like the table
    for obj in objects:
        add_object_body(spec, obj, np.eye(4), with_visual=False)
    return compile_spec(spec, where=where)


def _deepest_pairs(model: mujoco.MjModel, data: mujoco.MjData,
                   tolerance_m: float) -> dict[tuple[int, int], tuple[float, np.ndarray]]:
    """(body1, body2) -> (penetration depth > tolerance, normal (3,) from body1 to body2)."""
    pairs: dict[tuple[int, int], tuple[float, np.ndarray]] = {}
    for i in range(data.ncon):
        contact = data.contact[i]
        depth = -float(contact.dist)
        if depth <= tolerance_m:
            continue
        b1, b2 = int(model.geom_bodyid[contact.geom1]), int(model.geom_bodyid[contact.geom2])
        normal = np.array(contact.frame[:3], dtype=float)
        if b1 > b2:  # one key per pair, normal always from the lower to the higher body id
            b1, b2, normal = b2, b1, -normal
        if (b1, b2) not in pairs or depth > pairs[(b1, b2)][0]:
            pairs[(b1, b2)] = (depth, normal)
    return pairs


def _shifts_for_pair(depth: float, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Displacements (3,) of body1 and body2 that separate them by `depth` along `normal`."""
    if abs(normal[2]) >= VERTICAL_NORMAL_Z:
        lift = np.array([0.0, 0.0, depth / abs(normal[2])])
        # The body the normal points to is on top (normal goes from body1 to body2).
        return (np.zeros(3), lift) if normal[2] > 0 else (lift, np.zeros(3))
    horizontal = np.array([normal[0], normal[1], 0.0])
    norm = np.linalg.norm(horizontal)
    direction = horizontal / norm
    # Moving both bodies s along +-direction separates them by 2 s |n_h| along the normal.
    step = depth / (2.0 * norm)
    return -step * direction, step * direction


@dataclasses.dataclass
class _Placement:
    """The state one resolution works on: body i sits at start[i] + shift[i] (table frame,
    metres) in a collision-only model of the table and the objects."""

    model: mujoco.MjModel
    data: mujoco.MjData
    index_of: dict[int, int]  # MuJoCo body id -> object index; the table (world) is absent
    qpos_adr: list[int]  # (N,) qpos address of each object's free joint
    start: np.ndarray  # (N, 3) initial body positions
    shift: np.ndarray  # (N, 3) accumulated moves
    lifted: np.ndarray  # (N,) bool: moved up out of the table or off a neighbour below
    pushed: np.ndarray  # (N,) bool: moved away from another object
    lowest: np.ndarray  # (N,) lowest collision vertex z after the table lift
    tolerance: float  # penetration allowed, metres
    slack: float  # extra distance each separation adds, metres

    @classmethod
    def build(cls, objects: list[SceneObject], table: TablePlane, cfg: SceneConfig,
              statics: Sequence = ()) -> "_Placement":
        model = collision_model(objects, table, cfg, statics)
        body_ids = [model.body(obj.name).id for obj in objects]
        start = np.array([obj.table_from_body[:3, 3] for obj in objects], dtype=float)
        n = len(objects)
        return cls(model=model, data=mujoco.MjData(model),
                   index_of={b: i for i, b in enumerate(body_ids)},
                   qpos_adr=[model.jnt_qposadr[model.body_jntadr[b]] for b in body_ids],
                   start=start, shift=np.zeros_like(start), lifted=np.zeros(n, dtype=bool),
                   pushed=np.zeros(n, dtype=bool), lowest=np.zeros(n),
                   tolerance=cfg.overlap_tolerance_m,
                   slack=SLACK_FRACTION * cfg.overlap_tolerance_m)

    def centres(self) -> np.ndarray:
        """(N, 3) current body positions."""
        return self.start + self.shift

    def penetrations(self) -> dict[tuple[int, int], tuple[float, np.ndarray]]:
        """_deepest_pairs at the current positions."""
        for i, adr in enumerate(self.qpos_adr):
            self.data.qpos[adr:adr + 3] = self.start[i] + self.shift[i]
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_collision(self.model, self.data)
        return _deepest_pairs(self.model, self.data, self.tolerance)

    def objects_in(self, pairs: dict) -> set[int]:
        """Object indices that take part in any of `pairs`."""
        return {self.index_of[b] for pair in pairs for b in pair if b in self.index_of}


def table_lift(obj: SceneObject, cfg: SceneConfig) -> float:
    """How far `obj` must rise so no collision vertex lies below z = 0 - tolerance (0 when
    none does); it then rests a quarter tolerance above the table (SLACK_FRACTION)."""
    verts = obj.collision_vertices_table()
    if len(verts) and verts[:, 2].min() < -cfg.overlap_tolerance_m:
        return float(-verts[:, 2].min() + SLACK_FRACTION * cfg.overlap_tolerance_m)
    return 0.0


def lift_out_of_table(objects: list[SceneObject], cfg: SceneConfig) -> list[SceneObject]:
    """Copies of `objects` raised out of the table (table_lift; flag lifted_out_of_table,
    the move in overlap_shift_table). The pipeline lifts before trimming overlaps
    (sim/trim.py), so a lifted object does not press into one resting on it afterwards."""
    lifted = []
    for obj in objects:
        rise = table_lift(obj, cfg)
        if rise == 0.0:
            lifted.append(obj)
            continue
        pose = obj.table_from_body.copy()
        pose[2, 3] += rise
        lifted.append(dataclasses.replace(
            obj, table_from_body=pose, flags=sorted(set(obj.flags) | {FLAG_LIFTED}),
            overlap_shift_table=obj.overlap_shift_table + np.array([0.0, 0.0, rise])))
    return lifted


def _lift_out_of_table(placement: _Placement, objects: list[SceneObject],
                       cfg: SceneConfig) -> None:
    """Exact first guess for the table (table_lift); records each body's lowest vertex after
    the lift."""
    for i, obj in enumerate(objects):
        verts = obj.collision_vertices_table()
        placement.shift[i, 2] = table_lift(obj, cfg)
        placement.lifted[i] = placement.shift[i, 2] > 0.0
        placement.lowest[i] = (verts[:, 2].min() if len(verts) else 0.0) + placement.shift[i, 2]


def _object_pair_normal(placement: _Placement, b1: int, b2: int, normal: np.ndarray,
                        centres: np.ndarray) -> np.ndarray:
    """The separation direction (3,) of two objects whose deepest contact has `normal`.

    Interlocking part sets give contacts whose vertical normals disagree; lifting by each
    would make the pair climb over each other, so the body centres decide which is on top,
    once for the whole pair. A body that stands on the table cannot rest on another: such a
    pair is separated sideways (horizontal normal, else centre to centre, else +x).
    """
    i, j = placement.index_of[b1], placement.index_of[b2]
    up = centres[j, 2] - centres[i, 2]
    upper = j if normal[2] > 0 else i
    on_table = placement.lowest[upper] < STACKED_MIN_HEIGHT_M
    if abs(normal[2]) < VERTICAL_NORMAL_Z or not (on_table or np.sign(normal[2]) != np.sign(up)):
        return normal
    normal = normal * np.array([1.0, 1.0, 0.0])
    if np.linalg.norm(normal) < 1e-6:
        normal = centres[j] - centres[i]
        normal[2] = 0.0
        if np.linalg.norm(normal) < 1e-9:
            normal = np.array([1.0, 0.0, 0.0])
    return normal / np.linalg.norm(normal)


def _separate_along_normals(placement: _Placement) -> tuple[dict, set[int]]:
    """Up to MAX_ITERATIONS + 1 rounds of moving every penetrating pair apart along its
    contact normal (the table stays). Returns the pairs of the last round that found any
    (empty when all are resolved) and the objects still penetrating."""
    pairs: dict = {}
    unresolved: set[int] = set()
    for _ in range(MAX_ITERATIONS + 1):
        pairs = placement.penetrations()
        if not pairs:
            return pairs, set()
        unresolved = placement.objects_in(pairs)
        centres = placement.centres()
        for (b1, b2), (depth, normal) in sorted(pairs.items()):
            if b1 in placement.index_of and b2 in placement.index_of:
                normal = _object_pair_normal(placement, b1, b2, normal, centres)
            move1, move2 = _shifts_for_pair(depth + placement.slack, normal)
            for body, move in ((b1, move1), (b2, move2)):
                if body not in placement.index_of or not move.any():
                    continue  # the world body (table) does not move
                i = placement.index_of[body]
                placement.shift[i] += move
                other = b2 if body == b1 else b1
                if other in placement.index_of:
                    placement.pushed[i] = True
                else:
                    placement.lifted[i] = True
    return pairs, unresolved


def _separate_centres(placement: _Placement, pairs: dict) -> set[int]:
    """Fallback when normals did not suffice: contact normals of deeply interpenetrating part
    sets can cancel out, so move each object pair apart along the horizontal line between
    their centres, which always ends. Returns the objects still penetrating."""
    index_of = placement.index_of
    centres = placement.centres()
    for _ in range(FALLBACK_ITERATIONS):
        pairs = {k: v for k, v in pairs.items() if k[0] in index_of and k[1] in index_of}
        if not pairs:
            break
        for (b1, b2), (depth, _) in sorted(pairs.items()):
            i, j = index_of[b1], index_of[b2]
            away = (centres[j] - centres[i]) * np.array([1.0, 1.0, 0.0])
            norm = np.linalg.norm(away)
            away = away / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
            step = max(depth, FALLBACK_STEP_M) / 2 + placement.slack
            placement.shift[i] -= step * away
            placement.shift[j] += step * away
            placement.pushed[i] = placement.pushed[j] = True
        pairs = placement.penetrations()
        centres = placement.centres()
    return placement.objects_in(pairs)


def _placed_objects(objects: list[SceneObject], placement: _Placement,
                    unresolved: set[int]) -> list[SceneObject]:
    """Copies of `objects` at their resolved positions with their shifts and flags."""
    placed = []
    for i, obj in enumerate(objects):
        pose = obj.table_from_body.copy()
        pose[:3, 3] = placement.start[i] + placement.shift[i]
        flags = list(obj.flags)
        for flag, on in ((FLAG_LIFTED, placement.lifted[i]), (FLAG_PUSHED, placement.pushed[i]),
                         (FLAG_UNRESOLVED, i in unresolved)):
            if on and flag not in flags:
                flags.append(flag)
        placed.append(dataclasses.replace(
            obj, table_from_body=pose, flags=flags,
            overlap_shift_table=obj.overlap_shift_table + placement.shift[i]))
    return placed


def resolve_overlaps(objects: list[SceneObject], table: TablePlane, cfg: SceneConfig,
                     statics: Sequence = ()) -> list[SceneObject]:
    """Copies of `objects` moved so no collision geoms interpenetrate by more than
    cfg.overlap_tolerance_m (with each other or the table top at z = 0).

    Each returned object carries overlap_shift_table (3,) (its total move, metres) and the
    flags lifted_out_of_table / pushed_apart, or overlap_unresolved if MAX_ITERATIONS did not
    suffice. Poses are in the table frame. statics: fixed background parts (bin walls, a
    wall; see add_static_collision) that objects are moved out of like the table.
    """
    if not objects:
        return []
    placement = _Placement.build(objects, table, cfg, statics)
    _lift_out_of_table(placement, objects, cfg)
    pairs, unresolved = _separate_along_normals(placement)
    if unresolved:
        unresolved = _separate_centres(placement, pairs)
    return _placed_objects(objects, placement, unresolved)
