"""Settle check (as in mujoco_menagerie's model tests): load the scene FROM DISK, step a fixed
duration, fail on any MuJoCo warning, NaN, or a free body that drifts or turns too far.

Works on any MJCF file: the bodies measured are those with a free joint; a model without one
simply reports no drift.
"""
from __future__ import annotations


import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from real2sim.config import ValidationConfig
from real2sim.errors import ConfigError, SimulationError
from real2sim.sim.quaternions import quat_angle_deg
from real2sim.sim.scene import SceneObject
from real2sim.sim.write import load_model
from real2sim.types import StabilityReport

if TYPE_CHECKING:
    from real2sim.sim.robot import RobotHold

# `scene`: the options written in the file. `default`: MuJoCo's default mjOption (Euler,
# pyramidal cones, impratio 1, ...), what our bodies get inside a host scene that sets none:
# MjSpec.attach keeps the host's options and drops ours.
OPTION_SETS = ("scene", "default")


def _free_bodies(model: mujoco.MjModel) -> list[tuple[str, int]]:
    """(name, qpos address) of every body with a free joint, in body order."""
    found = []
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            body = int(model.jnt_bodyid[j])
            name = model.body(body).name or f"body_{body}"
            found.append((name, int(model.jnt_qposadr[j])))
    return found


def _warning_names(data: mujoco.MjData) -> list[str]:
    if not data.warning.number.any():  # the usual case, checked once a step: keep it cheap
        return []
    names = []
    for i in range(mujoco.mjtWarning.mjNWARNING.value):
        count = int(data.warning[i].number)
        if count:
            names.append(f"{mujoco.mjtWarning(i).name} (x{count})")
    return names


def use_default_options(model: mujoco.MjModel) -> None:
    """Replace every field of model.opt with MuJoCo's default (timestep included)."""
    default = mujoco.MjModel.from_xml_string("<mujoco/>").opt
    for name in (n for n in dir(default) if not n.startswith("_")):
        value = getattr(default, name)
        if isinstance(value, np.ndarray):
            getattr(model.opt, name)[:] = value
        elif not callable(value):
            setattr(model.opt, name, value)


def check_stability(xml_path: str | Path, cfg: ValidationConfig, options: str = "scene",
                    hold: RobotHold | None = None,
                    model: mujoco.MjModel | None = None) -> StabilityReport:
    """Step the scene in `xml_path` for cfg.seconds at the file's own timestep.

    options: "scene" (the file's physics options) or "default" (MuJoCo's defaults, see
    OPTION_SETS). hold: a robot held at its keyframe (sim/robot.py): its joints start at the
    keyframe and are put back there before every step, and its bodies are not measured.

    translation_m / rotation_deg: per free body, distance (m) and angle (deg) between the
    initial and final pose of its body frame. Stepping stops at the first MuJoCo warning or
    NaN (seconds then says how far it got). max_penetration_m: deepest contact seen at any
    step, as a positive depth (0 when nothing penetrates). Passes when every free body moves
    less than cfg.max_translation_m and turns less than cfg.max_rotation_deg, with no MuJoCo
    warning and no NaN. Raises SimulationError when MuJoCo cannot load the file. model: the
    file's MjModel loaded already (load_model; this check changes it), e.g. on another thread.
    """
    if cfg.seconds <= 0:
        raise ConfigError(f"validation.seconds = {cfg.seconds}: must be > 0")
    if options not in OPTION_SETS:
        raise ConfigError(f"options '{options}': choose one of {', '.join(OPTION_SETS)}")
    model = load_model(xml_path) if model is None else model
    if options == "default":
        use_default_options(model)
    data = mujoco.MjData(model)
    held = hold.bind(model) if hold is not None else None
    if held is not None:
        held.apply(data)
    mujoco.mj_forward(model, data)
    bodies = [(name, adr) for name, adr in _free_bodies(model)
              if held is None or name not in held.body_names]
    start = {name: data.qpos[adr:adr + 7].copy() for name, adr in bodies}
    steps = max(1, int(round(cfg.seconds / model.opt.timestep)))
    min_dist = 0.0
    has_nan = False
    warnings: list[str] = []
    steps_done = 0
    for _ in range(steps):
        if held is not None:
            held.apply(data)
        mujoco.mj_step(model, data)
        steps_done += 1
        if data.ncon:
            min_dist = min(min_dist, float(data.contact.dist[:data.ncon].min()))
        if not np.all(np.isfinite(data.qpos)):
            has_nan = True
        # MuJoCo resets the state after a bad-acceleration warning, so later poses mean
        # nothing: stop at the first warning (the scene fails either way).
        warnings = _warning_names(data)
        if warnings or has_nan:
            break
    translation, rotation, settled = {}, {}, {}
    for name, adr in bodies:
        pos, quat = data.qpos[adr:adr + 3].copy(), data.qpos[adr + 3:adr + 7].copy()
        translation[name] = float(np.linalg.norm(pos - start[name][:3]))
        rotation[name] = quat_angle_deg(start[name][3:], quat) if np.all(np.isfinite(quat)) \
            else float("nan")
        quat = quat / np.linalg.norm(quat) if np.all(np.isfinite(quat)) else quat
        settled[name] = (pos.tolist(), quat.tolist())
    drift_ok = all(translation[n] < cfg.max_translation_m and rotation[n] < cfg.max_rotation_deg
                   for n, _ in bodies)
    return StabilityReport(
        passed=bool(drift_ok and not warnings and not has_nan),
        seconds=steps_done * float(model.opt.timestep),
        translation_m=translation,
        rotation_deg=rotation,
        max_penetration_m=max(0.0, -min_dist),
        warnings=warnings,
        has_nan=has_nan,
        settled_poses=settled,
    )


def apply_settled_poses(objects: list[SceneObject], report: StabilityReport,
                        scene_from_table: np.ndarray | None = None) -> list[SceneObject]:
    """Copies of `objects` whose table_from_body is the settled pose from `report` (for
    --settle); rebuild and re-write the scene from them (place_and_write_scene).

    report.settled_poses are in the scene frame (the MJCF world); scene_from_table (4, 4) maps
    the table frame to it (None: identity). Objects absent from the report keep their pose. Raises
    SimulationError when a settled pose is NaN (the scene blew up; nothing safe to write).
    """
    table_from_scene = np.linalg.inv(np.eye(4) if scene_from_table is None
                                     else np.asarray(scene_from_table, dtype=float))
    settled = []
    for obj in objects:
        if obj.name not in report.settled_poses:
            settled.append(obj)
            continue
        pos, quat = (np.asarray(v, dtype=float) for v in report.settled_poses[obj.name])
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(quat))):
            raise SimulationError(f"{obj.name}: settled pose is NaN (the simulation diverged); "
                                  "run without --settle and inspect the scene")
        scene_from_body = np.eye(4)
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, quat / np.linalg.norm(quat))
        scene_from_body[:3, :3] = rotation.reshape(3, 3)
        scene_from_body[:3, 3] = pos
        table_from_body = table_from_scene @ scene_from_body
        settled.append(dataclasses.replace(obj, table_from_body=table_from_body))
    return settled


def default_options_check(xml_path: str | Path, cfg: ValidationConfig,
                          hold: RobotHold | None = None) -> dict:
    """scene.json "validation.default_options": the settle check under MuJoCo's default
    options ({"passed", "max_translation_m", "max_rotation_deg", "warnings", "has_nan"}), so a
    scene that stands only with its own options says so."""
    return default_options_record(check_stability(xml_path, cfg, options="default", hold=hold))


def default_options_record(report: StabilityReport) -> dict:
    """scene.json "validation.default_options" from a settle check under MuJoCo's defaults."""
    return {"passed": bool(report.passed),
            "max_translation_m": max(report.translation_m.values(), default=0.0),
            "max_rotation_deg": max(report.rotation_deg.values(), default=0.0),
            "warnings": list(report.warnings), "has_nan": bool(report.has_nan)}
