"""Repair instead of refuse: settle a scene that moved in validation, with bounded moves; and
the push test.

Bounded repair (settle_bounded): step the written scene for cfg.repair_seconds with every free
joint damped (REPAIR_DAMPING, so objects creep into rest instead of gaining momentum), then
compare each object's settled pose with its written pose. When every object moved at most
cfg.repair_max_translation_m and turned at most cfg.repair_max_rotation_deg, the settled poses
are the repaired scene (the caller re-writes and re-validates it); otherwise the repair fails
and names the objects that moved too far.

Push test (push_test): every object gets the same small horizontal velocity (cfg.push_speed_m_s
along the scene's +x, an impulse of m v) and the scene is stepped cfg.push_seconds. It passes
with no MuJoCo warning, no NaN, no body faster than PUSH_MAX_SPEED_M_S (an explosion) and no
object falling more than PUSH_MAX_DROP_M (off the table).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from real2sim.config import ValidationConfig
from real2sim.sim.quaternions import quat_angle_deg
from real2sim.sim.stability import _warning_names
from real2sim.sim.write import load_model

REPAIR_DAMPING = 2.0  # N s/m and N m s/rad on every free-joint dof while settling
PUSH_MAX_SPEED_M_S = 1.0  # a body faster than this after a 0.05 m/s push has exploded
PUSH_MAX_DROP_M = 0.03  # an object this far below its start fell (off the table or over)


@dataclass
class RepairResult:
    """Outcome of a bounded settle. Poses in the scene frame (the MJCF world)."""

    within_bounds: bool
    translation_m: dict[str, float]
    rotation_deg: dict[str, float]
    settled_poses: dict[str, tuple[list[float], list[float]]]
    moved: list[str] = field(default_factory=list)  # objects beyond the bounds


def _free_dofs(model: mujoco.MjModel) -> list[tuple[str, int, int]]:
    """(name, qpos address, dof address) of every body with a free joint, in body order."""
    return [(model.body(int(model.jnt_bodyid[j])).name, int(model.jnt_qposadr[j]),
             int(model.jnt_dofadr[j]))
            for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]


def settle_bounded(xml_path: str | Path, cfg: ValidationConfig) -> RepairResult:
    """Damped settle of the scene in `xml_path` (see the module doc)."""
    model = load_model(xml_path)
    bodies = [(name, adr) for name, adr, _ in _free_dofs(model)]
    for _, _, dof in _free_dofs(model):
        model.dof_damping[dof:dof + 6] = REPAIR_DAMPING
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    start = {name: data.qpos[adr:adr + 7].copy() for name, adr in bodies}
    for _ in range(max(1, int(round(cfg.repair_seconds / model.opt.timestep)))):
        mujoco.mj_step(model, data)
        if not np.all(np.isfinite(data.qpos)) or _warning_names(data):
            break
    translation, rotation, settled = {}, {}, {}
    for name, adr in bodies:
        pos, quat = data.qpos[adr:adr + 3].copy(), data.qpos[adr + 3:adr + 7].copy()
        finite = bool(np.all(np.isfinite(pos)) and np.all(np.isfinite(quat)))
        translation[name] = float(np.linalg.norm(pos - start[name][:3])) if finite else np.inf
        rotation[name] = quat_angle_deg(start[name][3:], quat) if finite else np.inf
        settled[name] = (pos.tolist(), (quat / np.linalg.norm(quat)).tolist() if finite
                         else quat.tolist())
    moved = [name for name, _ in bodies if translation[name] > cfg.repair_max_translation_m
             or rotation[name] > cfg.repair_max_rotation_deg]
    return RepairResult(not moved, translation, rotation, settled, moved)


def push_test(xml_path: str | Path, cfg: ValidationConfig,
              model: mujoco.MjModel | None = None) -> dict:
    """{"passed", "max_speed_m_s", "fell": [names], "warnings", "has_nan"} of the push test;
    model: the file's MjModel loaded already (load_model), e.g. on another thread."""
    model = load_model(xml_path) if model is None else model
    data = mujoco.MjData(model)
    bodies = _free_dofs(model)
    for _, _, dof in bodies:
        data.qvel[dof] = cfg.push_speed_m_s
    start_z = {name: float(data.qpos[adr + 2]) for name, adr, _ in bodies}
    max_speed, has_nan, warnings = 0.0, False, []
    for _ in range(max(1, int(round(cfg.push_seconds / model.opt.timestep)))):
        mujoco.mj_step(model, data)
        has_nan = not bool(np.all(np.isfinite(data.qpos)))
        warnings = _warning_names(data)
        if has_nan or warnings:
            break
        for _, _, dof in bodies:  # linear speed of each body
            max_speed = max(max_speed, float(np.linalg.norm(data.qvel[dof:dof + 3])))
    fell = [name for name, adr, _ in bodies
            if not start_z[name] - float(data.qpos[adr + 2]) < PUSH_MAX_DROP_M]
    return {"passed": bool(not has_nan and not warnings and not fell
                           and max_speed < PUSH_MAX_SPEED_M_S),
            "max_speed_m_s": max_speed, "fell": fell, "warnings": warnings, "has_nan": has_nan}
