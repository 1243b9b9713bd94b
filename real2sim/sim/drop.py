"""Lower objects that nothing holds from below onto what is under them, bottom-up.

Perception places a box where the photo shows the object's visible surface; an object whose
contact is hidden (in a bin, stacked behind another) or whose completed bottom is too short can
end up a few millimetres above what it stands on. Its support is then only what it touches
sideways (or nothing), and the first validation step lets it fall. drop_unsupported moves each
such object straight down, in steps of DROP_STEP_M, until it rests on something (a contact
below it, |n_z| >= VERTICAL_NORMAL_Z, within DROP_STEP_M) or the drop would exceed
MAX_DROP_M: a larger gap is a perception error that moving the object would hide, so the object
is left where it was and flagged `unsupported`. Objects are handled lowest first, so an object
dropped onto another sees it already lowered. Moves go into overlap_shift_table and the
displacement from the photographed pose that scene.json records.
"""
from __future__ import annotations

import dataclasses
from typing import Sequence

import mujoco
import numpy as np

from real2sim.config import SceneConfig
from real2sim.sim.overlap import collision_model
from real2sim.sim.support import VERTICAL_NORMAL_Z
from real2sim.types import TablePlane

MAX_DROP_M = 0.03  # the largest gap closed; beyond it the object is flagged, not moved
DROP_STEP_M = 0.001  # resolution of the drop
PENETRATION_M = 0.001  # a step that sinks the object this deep into anything is one too far
FLAG_DROPPED = "dropped_onto_support"
FLAG_UNSUPPORTED = "unsupported"


def needs_drop(obj) -> bool:
    """Nothing below it: not on the table, resting on no object (support is only what it
    touches sideways, or empty)."""
    return set(obj.support) == set(obj.touching)


def _contacts_of(model: mujoco.MjModel, data: mujoco.MjData, body: int
                 ) -> tuple[bool, float]:
    """(a contact below `body` is within DROP_STEP_M, the deepest contact distance of `body`,
    negative when penetrating) after mj_collision."""
    rests, deepest = False, np.inf
    for i in range(data.ncon):
        contact = data.contact[i]
        b1, b2 = (int(model.geom_bodyid[g]) for g in (contact.geom1, contact.geom2))
        if body not in (b1, b2):
            continue
        up = contact.frame[2] if body == b2 else -contact.frame[2]  # normal from geom1 to 2
        rests |= bool(up >= VERTICAL_NORMAL_Z and contact.dist <= DROP_STEP_M)
        deepest = min(deepest, float(contact.dist))
    return rests, deepest


def _drop_distance(model: mujoco.MjModel, data: mujoco.MjData, body: int, adr: int
                   ) -> float | None:
    """How far `body` goes down until it rests on something; None beyond MAX_DROP_M, or when
    the first step already sinks it (it is wedged sideways: moving it down would not help).
    Sinking is measured against the penetration it starts with (overlap resolution leaves up
    to its tolerance)."""
    start = data.qpos[adr + 2]  # adr: the body's free joint; its qpos is the body pose
    found, allowed = None, None
    for step in range(int(round(MAX_DROP_M / DROP_STEP_M)) + 1):
        data.qpos[adr + 2] = start - step * DROP_STEP_M
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        rests, deepest = _contacts_of(model, data, body)
        if allowed is None:
            allowed = min(deepest, 0.0) - PENETRATION_M
        if deepest < allowed:
            found = (step - 1) * DROP_STEP_M if step > 0 else None
            break
        if rests:
            found = step * DROP_STEP_M
            break
    data.qpos[adr + 2] = start - (found or 0.0)
    return found


def drop_unsupported(objects: list, table: TablePlane, cfg: SceneConfig,
                     statics: Sequence = ()) -> tuple[list, bool]:
    """(copies of `objects` with each one that needs_drop lowered onto what is below it, or
    flagged FLAG_UNSUPPORTED; whether any moved). Run infer_supports first and again after a
    move. Poses are in the table frame."""
    todo = [i for i, obj in enumerate(objects) if needs_drop(obj)]
    if not todo:
        return list(objects), False
    model = collision_model(objects, table, cfg, statics, where="dropping unsupported objects")
    model.geom_margin[:] = DROP_STEP_M  # report contacts just before they touch
    data = mujoco.MjData(model)
    bodies = [model.body(obj.name).id for obj in objects]
    joints = [model.jnt_qposadr[model.body_jntadr[b]] for b in bodies]
    for obj, adr in zip(objects, joints):  # the spec's bodies start at their poses
        data.qpos[adr:adr + 3] = obj.table_from_body[:3, 3]
    lowest = {i: objects[i].collision_vertices_table()[:, 2].min() for i in todo}
    out, moved = list(objects), False
    for i in sorted(todo, key=lambda i: (lowest[i], i)):
        obj = objects[i]
        drop = _drop_distance(model, data, bodies[i], joints[i])
        if drop is None:
            flags = sorted(set(obj.flags) | {FLAG_UNSUPPORTED})
            out[i] = dataclasses.replace(obj, flags=flags)
            continue
        if drop == 0.0:
            continue
        pose = obj.table_from_body.copy()
        pose[2, 3] -= drop
        out[i] = dataclasses.replace(
            obj, table_from_body=pose, flags=sorted(set(obj.flags) | {FLAG_DROPPED}),
            overlap_shift_table=obj.overlap_shift_table + np.array([0.0, 0.0, -drop]))
        moved = True
    return out, moved
