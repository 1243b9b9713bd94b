"""The `real2sim` command line: a thin typer layer over the library.

Every library error becomes one red line on stderr and its documented exit code.
"""
from __future__ import annotations

import json
import os
import sys
from contextlib import nullcontext
from functools import wraps
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="One RGB-D photo of a tabletop -> a MuJoCo scene you can trust.")
out = Console()
err = Console(stderr=True)


def _fail(message: str, code: int) -> None:
    # One line, always: MuJoCo's compiler messages span several.
    message = "; ".join(line.strip() for line in message.splitlines() if line.strip())
    err.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def handles_errors(func):
    """Turn Real2SimError into one red line plus its exit code; never a traceback.

    REAL2SIM_DEBUG=1 re-raises, for developers."""

    @wraps(func)
    def wrapper(*args, **kwargs):
        from real2sim.errors import Real2SimError
        try:
            return func(*args, **kwargs)
        except typer.Exit:
            raise
        except Real2SimError as exc:
            if os.environ.get("REAL2SIM_DEBUG"):
                raise
            _fail(str(exc), exc.exit_code)
        except KeyboardInterrupt as exc:
            written = getattr(exc, "output_complete", None)
            if written:
                _fail(f"interrupted after {written} was written completely", 130)
            _fail("interrupted; no output was changed", 130)
        except Exception as exc:  # a bug of ours: still one line, with a way to see more
            if os.environ.get("REAL2SIM_DEBUG"):
                raise
            _fail(f"internal error ({type(exc).__name__}: {exc}); rerun with REAL2SIM_DEBUG=1 "
                  "for the traceback and report it", 1)

    return wrapper


def _build_config(config: Optional[Path], **flags):
    from real2sim.config import BuildConfig, fast_config, load_config, merge_config
    # Precedence: defaults, then --fast, then the config file, then the explicit flags.
    base = fast_config(BuildConfig()) if flags.pop("fast") else BuildConfig()
    cfg = load_config(config, base=base)
    overrides: dict = {}
    for key, value in flags.items():
        if value is None:
            continue
        section, _, name = key.partition(".")
        if name:
            overrides.setdefault(section, {})[name] = value
        else:
            overrides[section] = value
    return merge_config(cfg, overrides, where="flags")


@app.command()
@handles_errors
def build(
    color: Path = typer.Argument(..., help="colour image, PNG or JPEG, 8-bit RGB"),
    depth: Path = typer.Argument(..., help="depth: 16-bit PNG in depth units, or .npy/.exr metres"),
    camera: Optional[str] = typer.Option(None, help="intrinsics file (JSON/YAML) or preset name"),
    extrinsics: Optional[str] = typer.Option(
        None, help="4x4 world_from_camera, JSON or .npy: the scene is written in that frame"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="output folder [default: ./<colour name>]"),
    backend: Optional[str] = typer.Option(
        None, help="dreamup3d_completion (default; --fast: geometric) | geometric | obs_only | "
                   "dreamup3d | dreamup3d_shape"),
    config: Optional[Path] = typer.Option(None, help="TOML/JSON config overrides"),
    depth_scale: Optional[float] = typer.Option(None, help="metres per depth unit [default 0.001]"),
    density: Optional[float] = typer.Option(None, help="object density, kg/m^3 [default 500]"),
    friction: Optional[float] = typer.Option(None, help="sliding friction [default 0.8]"),
    collision: Optional[str] = typer.Option(
        None, help="auto (a primitive where it fits, else hulls) | primitive | mesh [default auto]"),
    seed: Optional[int] = typer.Option(None, help="seed of every random choice [default 0]"),
    settle: bool = typer.Option(False, help="write the settled poses instead of the raw ones"),
    fast: bool = typer.Option(False, help="carving, coarser hulls, no preview: ~2x faster (docs/benchmarks.md)"),
    overwrite: bool = typer.Option(False, help="replace an existing output folder"),
    allow_empty: bool = typer.Option(False, help="write the table-only scene if no object is found"),
    strict: bool = typer.Option(False, help="exit 11 when the scene fails validation"),
    quiet: bool = typer.Option(False, help="no progress display"),
    as_json: bool = typer.Option(False, "--json", help="print the scene report as JSON"),
    robot: Optional[Path] = typer.Option(None, help="an MJCF robot to attach (docs/robots.md)"),
    robot_pose: Optional[str] = typer.Option(
        None, help="x,y,z,yaw of the robot: metres, degrees, table frame (default: table edge "
                   "nearest the camera, facing the objects)"),
    robot_keyframe: Optional[str] = typer.Option(
        None, help="robot keyframe held in validation (default: its first, else qpos0)"),
) -> None:
    """Build OUT/scene.xml (+ meshes, scene.json, preview.png) from one RGB-D image."""
    from real2sim.native import load_mujoco_without_gl
    load_mujoco_without_gl()  # a build's views are ray-cast: no OpenGL to import
    from real2sim.errors import ValidationFailed
    from real2sim.pipeline import build_scene
    from real2sim_cli.robot_commands import print_robot_summary, robot_request
    robot_wanted = robot_request(robot, robot_pose, robot_keyframe)
    cfg = _build_config(config, fast=fast, backend=backend, seed=seed,
                        **{"scene.density_kg_m3": density, "scene.friction": friction,
                           "collision.mode": collision, "validation.settle": settle or None})
    target = out_dir if out_dir is not None else Path.cwd() / color.stem
    show = not (quiet or as_json)
    with out.status("loading", spinner="dots") if show else nullcontext() as status:
        def progress(stage: str) -> None:
            if status is not None:
                status.update(f"{stage}")
        result = build_scene(color, depth, target, cfg, camera=camera, extrinsics=extrinsics,
                             depth_scale=depth_scale, overwrite=overwrite, progress=progress,
                             allow_empty=allow_empty, robot=robot_wanted)
    if as_json:
        print(json.dumps({"scene": result.scene, "timings_s": result.timings_s}, indent=2))
    elif not quiet:
        from real2sim_cli.render_build import print_build_summary
        print_build_summary(result, target, out, err)
        if "robot" in result.scene:
            print_robot_summary(result.scene["robot"], out)
    if strict and not result.stability.passed:
        moved = ", ".join(result.scene["validation"].get("moved", [])) or "no object"
        raise ValidationFailed(f"{target / 'scene.xml'} did not pass validation even after the "
                               f"bounded repair ({moved} moved; see scene.json 'validation'); "
                               "check those objects' segmentation, or try a lower --friction")


@app.command()
@handles_errors
def validate(
    scene: Path = typer.Argument(..., help="an MJCF file (ours or anyone's) or a scene folder"),
    seconds: float = typer.Option(2.0, help="simulated seconds"),
    options: str = typer.Option(
        "scene", help="scene: the file's physics options | default: MuJoCo's default options "
                      "(what our objects get inside a host scene, docs/robots.md)"),
    as_json: bool = typer.Option(False, "--json", help="print the report as JSON"),
) -> None:
    """Step a scene and check every free body stays put (exit 11 when it does not); a robot
    recorded in scene.json is held at its keyframe."""
    import dataclasses
    from real2sim.config import ValidationConfig
    from real2sim.errors import ValidationFailed
    from real2sim.sim.stability import check_stability
    from real2sim.sim.robot_scene import hold_from_scene_json
    path = scene / "scene.xml" if scene.is_dir() else scene
    report = check_stability(path, ValidationConfig(seconds=seconds), options=options,
                             hold=hold_from_scene_json(path))
    if as_json:
        print(json.dumps(dataclasses.asdict(report), indent=2, sort_keys=True))
    else:
        from real2sim_cli.render_build import print_stability_report
        print_stability_report(report, path, out)
    if not report.passed:
        raise typer.Exit(ValidationFailed.exit_code)


@app.command()
@handles_errors
def view(scene: Path = typer.Argument(..., help="an MJCF file or a scene folder")) -> None:
    """Open MuJoCo's interactive viewer on a scene (needs a display)."""
    from real2sim.errors import SimulationError
    path = scene / "scene.xml" if scene.is_dir() else scene
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY") and sys.platform.startswith("linux"):
        raise SimulationError(
            "no display found (DISPLAY is not set): `real2sim view` needs a screen; "
            f"use `real2sim validate {path}` or open {path} in MuJoCo on a desktop machine")
    import mujoco.viewer
    from real2sim.sim.write import load_model
    mujoco.viewer.launch(load_model(path))


@app.command()
@handles_errors
def diff(
    a: Path = typer.Argument(..., help="scene A: MJCF file or scene folder"),
    b: Path = typer.Argument(..., help="scene B: MJCF file or scene folder"),
    pos_tol: float = typer.Option(0.001, help="position tolerance, metres"),
    rot_tol: float = typer.Option(1.0, help="rotation tolerance, degrees"),
    mass_rtol: float = typer.Option(0.01, help="relative tolerance of mass and inertia"),
    geom_rtol: float = typer.Option(0.01, help="relative tolerance of mesh volume and bounds"),
    exact: bool = typer.Option(False, help="compare meshes by content hash"),
    as_json: bool = typer.Option(False, "--json", help="print the differences as JSON"),
) -> None:
    """Compare two scenes semantically: exit 0 when equal within tolerance, 1 when not, 2 on error."""
    from real2sim.errors import Real2SimError
    from real2sim.sim.diff import diff_scenes
    from real2sim_cli.render_diff import render_diff
    try:
        result = diff_scenes(a, b, pos_tol=pos_tol, rot_tol_deg=rot_tol, mass_rtol=mass_rtol,
                             geom_rtol=geom_rtol, exact_mesh=exact)
    except Real2SimError as exc:
        _fail(str(exc), 2)
    if as_json:
        print(result.to_json())
    else:
        render_diff(result, out)
    raise typer.Exit(0 if result.equal else 1)


def run() -> None:
    """Console-script entry point."""
    from real2sim_cli import data_commands  # noqa: F401  registers synth, eval, train
    from real2sim_cli import batch_commands  # noqa: F401  registers batch
    from real2sim_cli import export_commands  # noqa: F401  registers export
    from real2sim_cli import robot_commands  # noqa: F401  registers attach
    try:
        app()
    finally:
        # The interpreter's last garbage collections walk every object a build leaves (~0.2 s
        # with open3d, trimesh and MuJoCo loaded); frozen, they are skipped. atexit handlers,
        # module teardown and the OS reclaiming the memory still run.
        import gc
        gc.freeze()
