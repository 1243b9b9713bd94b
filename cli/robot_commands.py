"""`real2sim attach SCENE_DIR ROBOT.xml`: a robot into a built scene (docs/robots.md), and the
robot lines of the `build --robot` summary."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console

from real2sim_cli.main import app, err, handles_errors, out


def robot_request(robot: Optional[Path], pose: Optional[str], keyframe: Optional[str]):
    """The RobotRequest of the --robot flags, or None without --robot."""
    from real2sim.errors import ConfigError
    if robot is None:
        if pose is not None or keyframe is not None:
            raise ConfigError("--robot-pose and --robot-keyframe need --robot ROBOT.xml")
        return None
    # Only with --robot: sim.robot imports MuJoCo and its GL stack (~0.15 s), which a plain
    # build needs first at its sim stage.
    from real2sim.sim.robot import RobotRequest, parse_robot_pose
    return RobotRequest(Path(robot), None if pose is None else parse_robot_pose(pose), keyframe)


def print_robot_summary(record: dict, console: Console) -> None:
    """Where the robot stands, what it holds, the options it lost and what it touches."""
    pose = record["pose_table"]
    console.print(f"robot {record['file']} ({record['prefix']}...) at x {pose['x']:+.3f} "
                  f"y {pose['y']:+.3f} z {pose['z']:+.3f} m, yaw {pose['yaw_deg']:+.1f} deg "
                  f"({record['pose_source']} pose, table frame), holding keyframe "
                  f"{record['keyframe'] or 'qpos0'}", highlight=False)
    if record["dropped_options"]:
        dropped = ", ".join(f"{name} {value['robot']} -> {value['scene']}"
                            for name, value in record["dropped_options"].items())
        console.print(f"robot options replaced by the scene's: {dropped}", highlight=False)
    for hit in record["collisions"]:
        console.print(f"[yellow]robot collision:[/] {hit['robot_geom']} touches {hit['object']}"
                      f" ({1000 * hit['penetration_m']:.1f} mm deep, {hit['contacts']} "
                      "contacts) at the keyframe", highlight=False)
    if not record["collisions"]:
        console.print("robot touches nothing at its keyframe", highlight=False)


@app.command()
@handles_errors
def attach(
    scene: Path = typer.Argument(..., help="a scene folder written by `real2sim build`"),
    robot: Path = typer.Argument(..., help="the robot's MJCF file (e.g. a Menagerie arm)"),
    robot_pose: Optional[str] = typer.Option(
        None, help="x,y,z,yaw: metres and degrees in the table frame (default: at the table "
                   "edge nearest the camera, facing the objects)"),
    robot_keyframe: Optional[str] = typer.Option(
        None, help="the robot keyframe to hold (default: its first keyframe, else qpos0)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="output folder (default: "
                                                               "<SCENE>_robot beside SCENE)"),
    overwrite: bool = typer.Option(False, help="replace an existing output folder"),
    seconds: float = typer.Option(2.0, help="simulated seconds of the validation"),
    as_json: bool = typer.Option(False, "--json", help="print the new scene.json"),
) -> None:
    """Attach ROBOT.xml to a built scene with MjSpec.attach; validate with the robot held at
    its keyframe and report what it touches (exit 11 when the scene then fails)."""
    import dataclasses

    from real2sim.config import ValidationConfig
    from real2sim.errors import OutputError, ValidationFailed
    from real2sim.sim.robot_scene import attach_robot_to_scene_dir
    request = robot_request(robot, robot_pose, robot_keyframe)
    target = out_dir if out_dir is not None else scene.parent / f"{scene.name}_robot"
    if target.exists() and not overwrite:
        raise OutputError(f"{target} exists; pass --overwrite to replace it or choose another "
                          "--out")
    cfg = dataclasses.replace(ValidationConfig(), seconds=seconds)
    result = attach_robot_to_scene_dir(scene, request, target, cfg, overwrite=overwrite)
    if as_json:
        print(json.dumps(result, indent=2, sort_keys=True))
    else:
        from real2sim_cli.render_build import validation_line
        out.print(str(target / "scene.xml"), highlight=False)
        print_robot_summary(result["robot"], out)
        out.print(validation_line(result["validation"], len(result["objects"])))
        if not result["validation"].get("default_options", {}).get("passed", True):
            err.print("[yellow]warning:[/] the scene stands only with its own physics options, "
                      "not MuJoCo's defaults (see scene.json 'validation.default_options')")
    if not result["validation"]["passed"]:
        raise ValidationFailed(f"{target / 'scene.xml'}: the scene did not pass validation "
                               "with the robot at its keyframe (see scene.json 'robot."
                               "collisions'); try another --robot-pose or --robot-keyframe")
