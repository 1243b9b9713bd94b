"""A robot into a written scene folder: `build --robot` (after the scene is validated and
rendered without it) and `real2sim attach` (any folder `build` wrote) both end here.

The scene.xml is read back with MjSpec.from_file, the robot attached (sim/robot.py), the folder
written again (our meshes unchanged, the robot's under meshes/robot/), and the scene validated
with the robot held at its keyframe. scene.json gets a "robot" record:

    {"file": "arm.xml", "prefix": "robot/", "pose_source": "default" | "given",
     "pose_table": {"x", "y", "z", "yaw_deg"}, "scene_from_robot": 4x4, "keyframe": name | null,
     "hold": "qpos", "dropped_options": {name: {"robot", "scene"}},
     "collisions": [{"robot_geom", "object", "penetration_m", "contacts"}]}

"collisions": every contact, at the keyframe before any step, between a robot geom and a geom
that is not the robot's: "object" is the other body's name (`object_03`), or the geom's name
for the table, the floor and static parts; penetration_m the deepest of its contacts (0 when
they only touch).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from real2sim.config import ValidationConfig
from real2sim.errors import InputFileError
from real2sim.io.atomic import atomic_output_dir
from real2sim.io.json_format import format_json
from real2sim.sim.robot import (RobotAttachment, RobotHold, RobotRequest, attach_robot,
                                choose_keyframe, default_robot_pose_table, load_robot_spec)
from real2sim.sim.stability import check_stability, default_options_check
from real2sim.sim.write import SCENE_FILE, load_model, write_scene
from real2sim.types import StabilityReport


@dataclass
class RobotResult:
    """The scene's validation with the robot held, the hold, and scene.json's "robot"."""

    stability: StabilityReport
    hold: RobotHold
    record: dict


def load_scene_spec(xml_path: str | Path) -> mujoco.MjSpec:
    """MjSpec of a written scene with the bytes of its mesh and texture files in spec.assets
    (write_scene needs them to write the scene again)."""
    xml_path = Path(xml_path)
    load_model(xml_path)  # one clear line when it is missing or broken
    spec = mujoco.MjSpec.from_file(str(xml_path))
    folders = {"mesh": spec.compiler.meshdir or ".", "texture": spec.compiler.texturedir or "."}
    items = [("mesh", m) for m in [*spec.meshes, *spec.hfields] if m.file]
    items += [("texture", t) for t in spec.textures if t.file]
    for kind, item in items:
        path = xml_path.parent / folders[kind] / item.file
        try:
            spec.assets[item.file] = path.read_bytes()
        except OSError as exc:
            raise InputFileError(f"{path}: cannot read it ({exc.strerror}); keep the scene "
                                 "folder whole (scene.xml with its meshes/)") from None
    return spec


def robot_collisions(xml_path: str | Path, hold: RobotHold) -> list[dict]:
    """scene.json "robot.collisions" (see the module doc), sorted by robot geom and object."""
    model = load_model(xml_path)
    data = mujoco.MjData(model)
    held = hold.bind(model)
    held.apply(data)
    mujoco.mj_forward(model, data)
    found: dict[tuple[str, str], list[float]] = {}
    for contact in data.contact[:data.ncon]:
        geoms = (int(contact.geom1), int(contact.geom2))
        robot_side = [held.owns_body(int(model.geom_bodyid[g])) for g in geoms]
        if robot_side[0] == robot_side[1]:
            continue
        robot_geom, other = geoms if robot_side[0] else geoms[::-1]
        key = (_geom_label(model, robot_geom), _other_label(model, other))
        found.setdefault(key, []).append(max(0.0, -float(contact.dist)))
    return [{"robot_geom": robot_geom, "object": other, "penetration_m": max(depths),
             "contacts": len(depths)} for (robot_geom, other), depths in sorted(found.items())]


def _geom_label(model: mujoco.MjModel, geom: int) -> str:
    """A geom's name, or `<body name> geom <k>` (k-th geom of its body) when it has none."""
    if model.geom(geom).name:
        return model.geom(geom).name
    body = int(model.geom_bodyid[geom])
    return f"{model.body(body).name} geom {geom - int(model.body_geomadr[body])}"


def _other_label(model: mujoco.MjModel, geom: int) -> str:
    body = int(model.geom_bodyid[geom])
    return model.body(body).name if body != 0 else _geom_label(model, geom)


def robot_record(attachment: RobotAttachment, collisions: list[dict]) -> dict:
    """scene.json "robot" (see the module doc)."""
    x, y, z, yaw = attachment.pose_table
    return {"file": attachment.file, "prefix": attachment.prefix,
            "pose_source": attachment.pose_source,
            "pose_table": {"x": x, "y": y, "z": z, "yaw_deg": yaw},
            "scene_from_robot": np.asarray(attachment.scene_from_robot).tolist(),
            "keyframe": attachment.keyframe, "hold": "qpos",
            "dropped_options": attachment.dropped_options, "collisions": collisions}


def add_robot(xml_path: str | Path, request: RobotRequest, out_dir: str | Path,
              extent_table: tuple, table_from_cam: np.ndarray, scene_from_table: np.ndarray,
              target_table: np.ndarray, cfg: ValidationConfig) -> RobotResult:
    """Attach the robot into the scene at `xml_path`, write the result into `out_dir` (may be
    the scene's own folder) and validate it with the robot held.

    extent_table, table_from_cam: the table (TablePlane.extent_table, .table_from_cam);
    scene_from_table (4, 4); target_table (3,): what the default pose faces, table frame."""
    spec = load_scene_spec(xml_path)
    if request.pose_table is not None:
        pose, source = request.pose_table, "given"
    else:
        pose, source = default_robot_pose_table(extent_table, table_from_cam, target_table), \
            "default"
    attachment = attach_robot(spec, request, scene_from_table, pose, source)
    written = write_scene(spec, out_dir)
    hold = attachment.hold()
    stability = check_stability(written, cfg, hold=hold)
    return RobotResult(stability, hold, robot_record(attachment, robot_collisions(written, hold)))


def hold_from_scene_json(xml_path: str | Path) -> RobotHold | None:
    """The robot hold recorded in the scene.json beside `xml_path`, or None (no scene.json,
    or no robot in it): `real2sim validate` holds the robot as the build did."""
    path = Path(xml_path).parent / "scene.json"
    if not path.is_file():
        return None
    try:
        robot = json.loads(path.read_text()).get("robot")
    except (ValueError, AttributeError):
        return None
    if not isinstance(robot, dict) or "prefix" not in robot:
        return None
    keyframe = robot.get("keyframe")
    return RobotHold(robot["prefix"], None if keyframe is None else robot["prefix"] + keyframe)


def _read_scene_json(scene_dir: Path) -> dict:
    path = scene_dir / "scene.json"
    if not (scene_dir / SCENE_FILE).is_file() or not path.is_file():
        raise InputFileError(f"{scene_dir}: not a scene folder (scene.xml and scene.json); "
                             "pass a folder written by `real2sim build`")
    try:
        scene = json.loads(path.read_text())
        complete = "extent_table_frame" in scene["table"] and "world_from_camera" in scene
    except (ValueError, KeyError, TypeError):
        complete = False
    if not complete:
        raise InputFileError(f"{path}: not a real2sim scene.json (no table or camera "
                             "record); rebuild the scene with `real2sim build`")
    if scene.get("robot"):
        raise InputFileError(f"{scene_dir} already has a robot ({scene['robot'].get('file')}); "
                             "attach to the scene folder built without it")
    return scene


def _objects_centre_table(scene: dict, table_from_scene: np.ndarray) -> np.ndarray:
    """Mean object position in the table frame (the table's centre when there is none)."""
    positions = [obj["position"] for obj in scene.get("objects", [])]
    if not positions:
        xmin, xmax, ymin, ymax = scene["table"]["extent_table_frame"]
        return np.array([(xmin + xmax) / 2, (ymin + ymax) / 2, 0.0])
    points = np.c_[np.asarray(positions, dtype=float), np.ones(len(positions))]
    return (points @ table_from_scene.T)[:, :3].mean(axis=0)


def updated_validation(old: dict, stability: StabilityReport) -> dict:
    """scene.json "validation" with the verdict and drift of the check with the robot (the
    repair and push-test records of the build are kept)."""
    return {**old, "passed": bool(stability.passed), "seconds": stability.seconds,
            "max_translation_m": max(stability.translation_m.values(), default=0.0),
            "max_rotation_deg": max(stability.rotation_deg.values(), default=0.0),
            "max_penetration_m": stability.max_penetration_m,
            "warnings": list(stability.warnings), "has_nan": bool(stability.has_nan)}


def attach_robot_to_scene_dir(scene_dir: str | Path, request: RobotRequest,
                              out_dir: str | Path, cfg: ValidationConfig,
                              overwrite: bool = False) -> dict:
    """`real2sim attach`: the scene folder `scene_dir` plus the robot, written atomically to
    `out_dir` (scene.xml, meshes/, scene.json with "robot" and the new validation); returns
    the new scene.json content. The preview and timings of the build are not copied (the
    preview shows no robot)."""
    scene_dir = Path(scene_dir)
    scene = _read_scene_json(scene_dir)
    scene_from_table = np.asarray(scene["table"].get("scene_from_table", np.eye(4)), dtype=float)
    table_from_scene = np.linalg.inv(scene_from_table)
    table_from_cam = table_from_scene @ np.asarray(scene["world_from_camera"], dtype=float)
    with atomic_output_dir(Path(out_dir), overwrite) as tmp:
        result = add_robot(scene_dir / SCENE_FILE, request, tmp,
                           tuple(scene["table"]["extent_table_frame"]), table_from_cam,
                           scene_from_table, _objects_centre_table(scene, table_from_scene), cfg)
        scene["robot"] = result.record
        scene["validation"] = updated_validation(scene.get("validation", {}), result.stability)
        if cfg.default_options:
            scene["validation"]["default_options"] = default_options_check(
                Path(tmp) / SCENE_FILE, cfg, result.hold)
        for obj in scene.get("objects", []):
            obj["stability"] = {"translation_m": result.stability.translation_m.get(obj["name"]),
                                "rotation_deg": result.stability.rotation_deg.get(obj["name"])}
        (Path(tmp) / "scene.json").write_text(format_json(scene))
    return scene


def check_robot_request(request: RobotRequest) -> None:
    """Fail before any work on a missing or broken robot file or an unknown keyframe."""
    choose_keyframe(load_robot_spec(request.path), request.keyframe, str(request.path))



def add_robot_to_build(xml_path: str | Path, request: RobotRequest, table, objects: list,
                       scene_from_table: np.ndarray | None, cfg: ValidationConfig) -> RobotResult:
    """add_robot for `build --robot`: into the build's own folder, the default pose facing the
    objects' centre (SceneObject.table_from_body positions; the table's centre without any)."""
    if objects:
        target = np.mean([np.asarray(o.table_from_body)[:3, 3] for o in objects], axis=0)
    else:
        xmin, xmax, ymin, ymax = table.extent_table
        target = np.array([(xmin + xmax) / 2, (ymin + ymax) / 2, 0.0])
    return add_robot(xml_path, request, Path(xml_path).parent, tuple(table.extent_table),
                     table.table_from_cam, np.eye(4) if scene_from_table is None
                     else scene_from_table, target, cfg)
