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

import mujoco
import numpy as np

from real2sim.config import SceneConfig
from real2sim.sim.scene import FLAG_LIFTED, FLAG_PUSHED, FLAG_UNRESOLVED, SceneObject
from real2sim.sim.spec import add_object_body, add_table, compile_spec, new_scene_spec
from real2sim.types import TablePlane

MAX_ITERATIONS = 100  # each iteration removes the deepest penetration of every pair
STACKED_MIN_HEIGHT_M = 0.01  # a body lower than this above the table stands on it
FALLBACK_ITERATIONS = 200  # centre-to-centre separation steps when normals did not suffice
FALLBACK_STEP_M = 0.002  # smallest separation step of the fallback
VERTICAL_NORMAL_Z = 0.7  # |n_z| above this (45 deg from horizontal) counts as stacking
# Move a little past zero so the pair stays apart after MuJoCo's solver tolerance; a quarter
# of the tolerance keeps resting contact (no visible gap).
SLACK_FRACTION = 0.25


def _collision_model(objects: list[SceneObject], table: TablePlane,
                     cfg: SceneConfig) -> mujoco.MjModel:
    spec = new_scene_spec(cfg)
    add_table(spec, table, objects, cfg, np.eye(4))
    for obj in objects:
        add_object_body(spec, obj, np.eye(4), with_visual=False)
    return compile_spec(spec, where="overlap resolution")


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


def resolve_overlaps(objects: list[SceneObject], table: TablePlane,
                     cfg: SceneConfig) -> list[SceneObject]:
    """Copies of `objects` moved so no collision geoms interpenetrate by more than
    cfg.overlap_tolerance_m (with each other or the table top at z = 0).

    Each returned object carries overlap_shift_table (3,) (its total move, metres) and the
    flags lifted_out_of_table / pushed_apart, or overlap_unresolved if MAX_ITERATIONS did not
    suffice. Poses are in the table frame.
    """
    if not objects:
        return []
    model = _collision_model(objects, table, cfg)
    data = mujoco.MjData(model)
    body_ids = [model.body(obj.name).id for obj in objects]
    index_of = {b: i for i, b in enumerate(body_ids)}
    start = np.array([obj.table_from_body[:3, 3] for obj in objects], dtype=float)  # (N, 3)
    shift = np.zeros_like(start)
    lifted = np.zeros(len(objects), dtype=bool)
    pushed = np.zeros(len(objects), dtype=bool)
    tolerance = cfg.overlap_tolerance_m
    slack = SLACK_FRACTION * tolerance
    qpos_adr = [model.jnt_qposadr[model.body_jntadr[b]] for b in body_ids]

    # Exact first guess for the table: the lowest collision vertex must not be below z = 0.
    for i, obj in enumerate(objects):
        verts = obj.collision_vertices_table()
        if len(verts) and verts[:, 2].min() < -tolerance:
            shift[i, 2] = -verts[:, 2].min() + slack
            lifted[i] = True

    lowest = np.array([obj.collision_vertices_table()[:, 2].min()
                       if len(obj.collision_vertices_table()) else 0.0
                       for obj in objects]) + shift[:, 2]  # (N,) after the table lift
    unresolved = set()
    for _ in range(MAX_ITERATIONS + 1):
        for i, adr in enumerate(qpos_adr):
            data.qpos[adr:adr + 3] = start[i] + shift[i]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        pairs = _deepest_pairs(model, data, tolerance)
        if not pairs:
            unresolved = set()
            break
        unresolved = {index_of[b] for pair in pairs for b in pair if b in index_of}
        centres = start + shift
        for (b1, b2), (depth, normal) in sorted(pairs.items()):
            if b1 in index_of and b2 in index_of:
                # Interlocking part sets give contacts whose vertical normals disagree; lifting
                # by each would make the pair climb over each other. Let the body centres
                # decide which is on top, once for the whole pair.
                up = centres[index_of[b2], 2] - centres[index_of[b1], 2]
                upper = index_of[b2] if normal[2] > 0 else index_of[b1]
                # A body that stands on the table cannot rest on another: separate sideways.
                on_table = lowest[upper] < STACKED_MIN_HEIGHT_M
                if abs(normal[2]) >= VERTICAL_NORMAL_Z and (
                        on_table or np.sign(normal[2]) != np.sign(up)):
                    normal = normal * np.array([1.0, 1.0, 0.0])
                    if np.linalg.norm(normal) < 1e-6:
                        normal = centres[index_of[b2]] - centres[index_of[b1]]
                        normal[2] = 0.0
                        if np.linalg.norm(normal) < 1e-9:
                            normal = np.array([1.0, 0.0, 0.0])
                    normal = normal / np.linalg.norm(normal)
            move1, move2 = _shifts_for_pair(depth + slack, normal)
            for body, move in ((b1, move1), (b2, move2)):
                if body not in index_of or not move.any():
                    continue  # the world body (table) does not move
                i = index_of[body]
                shift[i] += move
                other = b2 if body == b1 else b1
                if other in index_of:
                    pushed[i] = True
                else:
                    lifted[i] = True

    if unresolved:
        # Contact normals of deeply interpenetrating part sets can cancel out; fall back to
        # moving each pair apart along the line between their centres, which always ends.
        centres = start + shift
        for _ in range(FALLBACK_ITERATIONS):
            pairs = {k: v for k, v in pairs.items() if k[0] in index_of and k[1] in index_of}
            if not pairs:
                break
            for (b1, b2), (depth, _) in sorted(pairs.items()):
                i, j = index_of[b1], index_of[b2]
                away = (centres[j] - centres[i]) * np.array([1.0, 1.0, 0.0])
                norm = np.linalg.norm(away)
                away = away / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
                step = max(depth, FALLBACK_STEP_M) / 2 + slack
                shift[i] -= step * away
                shift[j] += step * away
                pushed[i] = pushed[j] = True
            for k, adr in enumerate(qpos_adr):
                data.qpos[adr:adr + 3] = start[k] + shift[k]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_collision(model, data)
            pairs = _deepest_pairs(model, data, tolerance)
            centres = start + shift
        unresolved = {index_of[b] for pair in pairs for b in pair if b in index_of}

    placed = []
    for i, obj in enumerate(objects):
        pose = obj.table_from_body.copy()
        pose[:3, 3] = start[i] + shift[i]
        flags = list(obj.flags)
        for flag, on in ((FLAG_LIFTED, lifted[i]), (FLAG_PUSHED, pushed[i]),
                         (FLAG_UNRESOLVED, i in unresolved)):
            if on and flag not in flags:
                flags.append(flag)
        placed.append(dataclasses.replace(obj, table_from_body=pose, flags=flags,
                                          overlap_shift_table=obj.overlap_shift_table + shift[i]))
    return placed
