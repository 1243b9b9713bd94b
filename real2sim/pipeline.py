"""The one place that chains the stages: frame -> perception -> geometry -> sim -> outputs.

Output folder layout (all paths relative, deterministic bytes for the same inputs):
    scene.xml      MJCF built with MjSpec
    meshes/*.obj   visual and collision meshes
    scene.json     everything a person or a test reads about the build (no timings)
    timings.json   per-stage wall times (kept apart so scene.json stays byte-identical)
    preview.png    input photo, segmentation overlay and a render from input_camera
"""
from __future__ import annotations

import dataclasses
import functools
import re
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable


import numpy as np

from real2sim.config import BuildConfig, check_build_numbers
from real2sim.errors import ConfigError, PerceptionError
from real2sim.io.json_format import format_json
from real2sim.scene_report import scene_from_table_frame
from real2sim.transforms import transform_points
from real2sim.types import PerceptionResult, RGBDFrame, StabilityReport


# name -> (module, function, description); imported lazily so `real2sim --help` stays fast and
# the model's torch import is paid only by the backends that need it.
BACKENDS: dict[str, tuple[str, str, str]] = {
    "geometric": ("real2sim.backends", "perceive_geometric_completed",
                  "training-free: min-volume boxes and free-space carving completion"),
    "obs_only": ("real2sim.backends", "perceive_observed_only",
                 "ObPose-style baseline: boxes and shapes from the observed points only"),
    "dreamup3d": ("real2sim.backends", "perceive_dreamup3d_full",
                  "the learned DreamUp3D model: segmentation, completion and poses"),
    "dreamup3d_shape": ("real2sim.backends", "perceive_dreamup3d_shape",
                        "geometric segmentation, learned DreamUp3D shape completion"),
    "dreamup3d_completion": ("real2sim.backends", "perceive_dreamup3d_completion",
                             "geometric segmentation and carving, then DreamUp3D's per-object "
                             "carving-conditioned GRAF completion and box refit"),
}

Progress = Callable[[str], None]


@dataclass
class BuildResult:
    """Everything a build produced, in memory (the eval runner reads this)."""

    perception: PerceptionResult
    objects: list  # real2sim.sim.scene.SceneObject, in scene order
    stability: StabilityReport | None
    fidelity: dict
    timings_s: dict[str, float]
    scene: dict  # the content of scene.json
    out_dir: Path | None
    warnings: list[str] = field(default_factory=list)


def resolve_backend(name: str) -> Callable:
    """The perception function of a backend name; ConfigError lists the valid names.

    `dreamup3d_obsNN` (NN in 1..100) is dreamup3d refitting each box over only NN % of the
    object's observed points plus its completed points (the paper's Table III variants)."""
    match = re.fullmatch(r"dreamup3d_obs(\d{1,3})", name)
    if match and 1 <= int(match.group(1)) <= 100:
        from real2sim.backends import perceive_dreamup3d_fraction
        return functools.partial(perceive_dreamup3d_fraction,
                                 observed_fraction=int(match.group(1)) / 100)
    if name not in BACKENDS:
        raise ConfigError(
            f"unknown backend '{name}'; choose one of: {', '.join(sorted(BACKENDS))}, "
            "dreamup3d_obsNN")
    module_name, func_name, _ = BACKENDS[name]
    import importlib
    return getattr(importlib.import_module(module_name), func_name)


class _Timer:
    def __init__(self, progress: Progress | None):
        self.timings: dict[str, float] = {}
        self._progress = progress

    @contextmanager
    def stage(self, name: str):
        if self._progress:
            self._progress(name)
        start = time.perf_counter()
        try:
            yield
        finally:
            # a stage run again (the carving fallback rebuilds) adds to its time
            self.timings[name] = round(self.timings.get(name, 0.0)
                                       + time.perf_counter() - start, 4)


def _rgba(obj) -> tuple[float, float, float, float]:
    r, g, b = (float(round(c, 4)) for c in obj.mean_color)
    return (r, g, b, 1.0)


def build_scene_from_frame(frame: RGBDFrame, cfg: BuildConfig, out_dir: Path | None = None,
                           progress: Progress | None = None,
                           allow_empty: bool = False) -> BuildResult:
    """Build a scene from a loaded frame into `out_dir` (a temporary folder when None, deleted
    afterwards: validation needs the files on disk, the in-memory result survives)."""
    check_build_numbers(cfg)
    if out_dir is None:
        with tempfile.TemporaryDirectory(prefix="real2sim-") as tmp:
            result = _build_into(frame, cfg, Path(tmp), progress, allow_empty)
            result.out_dir = None
            return result
    out_dir.mkdir(parents=True, exist_ok=True)
    return _build_into(frame, cfg, out_dir, progress, allow_empty)


def _build_into(frame: RGBDFrame, cfg: BuildConfig, out_dir: Path, progress: Progress | None,
                allow_empty: bool, robot=None) -> BuildResult:
    # The heavy stage modules (trimesh, open3d, MuJoCo) are imported in the stage that first
    # uses them: timings.json charges each stage its imports and the first stage starts early.
    from real2sim.geometry.decompose import start_decomposition_pool

    timer = _Timer(progress)
    perceive = resolve_backend(cfg.backend)
    start_decomposition_pool(cfg.decomposition)  # workers import CoACD while perception runs
    with timer.stage("perception"):
        perception = perceive(frame, cfg)
    if not perception.objects and not allow_empty:
        raise PerceptionError(
            "no object found on the table; check --depth-scale and the camera, lower "
            "perception.min_object_points, or pass --allow-empty to write the empty table scene")

    # None: the scene frame is the table frame; with --extrinsics it is the user's frame.
    scene_from_table = (None if frame.scene_from_cam is None
                        else scene_from_table_frame(frame, perception.table))
    from real2sim.sim.checks_ahead import ChecksAhead
    ahead = ChecksAhead(cfg.validation)  # default options and push test beside the settle
    try:
        return _build_checked(frame, cfg, out_dir, perception, scene_from_table, timer, ahead,
                              robot)
    finally:
        ahead.close()


def _build_checked(frame: RGBDFrame, cfg: BuildConfig, out_dir: Path, perception,
                   scene_from_table, timer: _Timer, ahead, robot) -> BuildResult:
    """_build_into after perception: assemble, carving fallback, the checks of the scene
    kept, renders and the report files. ahead: sim/checks_ahead.ChecksAhead."""
    from real2sim.scene_report import scene_summary
    assemble = functools.partial(_assemble, frame=frame, cfg=cfg, out_dir=out_dir,
                                 scene_from_table=scene_from_table, timer=timer, memo={},
                                 ahead=ahead)
    perceived = perception
    perception, xml_path, objects, stability, checks = assemble(perceived)
    default_check = None
    if cfg.validation.default_options and cfg.validation.revert_on_default_options:
        def default_check(xml_path):  # timed: the fallback runs it for every attempt
            with timer.stage("default_options"):
                return ahead.default_options(xml_path)
    from real2sim.sim.write import read_scene_files, restore_scene_files
    (perception, xml_path, objects, stability, checks), under_defaults = _carving_fallback(
        perceived, (xml_path, objects, stability, checks), assemble, cfg, default_check,
        keep=functools.partial(read_scene_files, out_dir),
        put_back=functools.partial(restore_scene_files, out_dir))
    if cfg.validation.push_test:  # once, on the scene kept: the fallback does not read it
        with timer.stage("push_test"):
            checks["push"] = ahead.push(xml_path)
    fidelity: dict = {}
    if cfg.render.fidelity or cfg.render.preview:
        fidelity = _render_outputs(xml_path, frame, perception, objects, cfg, out_dir, timer)
    hold, robot_record = None, None
    if robot is not None:  # after the render: fidelity and preview compare the objects alone
        from real2sim.sim.robot_scene import add_robot_to_build
        with timer.stage("robot"):
            added = add_robot_to_build(xml_path, robot, perception.table, objects,
                                       scene_from_table, cfg.validation)
        stability, hold, robot_record = added.stability, added.hold, added.record
    if cfg.validation.default_options:
        from real2sim.sim.stability import default_options_check, default_options_record
        with timer.stage("default_options"):
            if robot is None:  # the fallback stepped this scene, or it was started beside it
                checks["default_options"] = default_options_record(
                    under_defaults if under_defaults is not None
                    else ahead.default_options(xml_path))
            else:
                checks["default_options"] = default_options_check(xml_path, cfg.validation,
                                                                  hold)

    timings = {**{f"perception.{k}": v for k, v in perception.timings_s.items()}, **timer.timings}
    scene = scene_summary(frame, perception, objects, stability, fidelity, cfg, checks)
    if robot_record is not None:
        scene["robot"] = robot_record
    _write_json(out_dir / "scene.json", scene)
    _write_json(out_dir / "timings.json", {"timings_s": timings})
    warnings = _build_warnings(stability, checks)
    return BuildResult(perception, objects, stability, fidelity, timings, scene, out_dir, warnings)


def _assemble(perceived, frame: RGBDFrame, cfg: BuildConfig, out_dir: Path, scene_from_table,
              timer: _Timer, memo: dict | None = None, ahead=None):
    """Geometry, contacts, MJCF and validation of perceived objects: (perception with its
    static parts as written, scene.xml, the objects as written, stability, checks).
    memo: see _scene_objects; ahead: a ChecksAhead told of the scene before its settle check."""
    objects, perception = _scene_objects(perceived, cfg, timer, memo)
    points_table = [o.points_table for o in perception.objects]

    from real2sim.sim.placement import prepare_contacts
    from real2sim.sim.write import place_and_write_scene
    prepare = functools.partial(prepare_contacts, table=perception.table, cfg=cfg.scene,
                                statics=perception.statics, points_table=points_table)

    write = functools.partial(place_and_write_scene, perception.table,
                              intrinsics=frame.intrinsics,
                              table_from_cam=perception.table.table_from_cam, cfg=cfg.scene,
                              out_dir=out_dir, scene_from_table=scene_from_table,
                              prepare=prepare, statics=perception.statics)
    with timer.stage("mjcf"):
        xml_path, objects = write(objects=objects)
    xml_path, objects, stability, checks = _validate(xml_path, objects, write, cfg,
                                                     scene_from_table, timer, ahead)
    return perception, xml_path, objects, stability, checks


CARVING_FALLBACK = "learned_shape_reverted"  # flag of an object rebuilt from its carving
PRIMITIVE_FALLBACK = "primitive_reverted"  # flag of an object whose primitive gave way to hulls


def _carving_fallback(perceived, first: tuple, assemble: Callable, cfg: BuildConfig,
                      default_check: Callable | None = None, *, keep: Callable,
                      put_back: Callable):
    """Learned shapes that do not stand as photographed fall back to the carving their
    completion replaced (ObjectEstimate.carved). Wrong, worst first: the scene fails
    validation (the objects that moved), or a learned object had to be pushed from its
    photographed pose beyond the repair bounds to clear a neighbour (a completion grown into
    it); then, a scene that stands only with our physics options (default_check(xml) -> the
    StabilityReport under MuJoCo's defaults; None skips it). The smallest change is tried
    first: the wrong objects that got a primitive collider get the convex hulls of the same
    shape instead (an exact box or cylinder leaning on a bin wall can tip where the hulls of
    its completed shape stand); then the wrong learned objects are rebuilt from the carving,
    then every learned object; the least wrong scene is kept, the learned one on a tie,
    put back when a later attempt was written last (keep() -> the files the last assemble
    wrote, put_back(files) writes them again: the kept scene is not assembled twice).
    first: (scene.xml, objects, stability, checks) of the learned scene. Returns (the kept scene as _assemble returns it,
    its StabilityReport under MuJoCo's defaults or None when not stepped)."""
    from real2sim.scene_report import object_names
    names = object_names(len(perceived.objects))

    def problems(result, estimates) -> tuple[int, set[str], StabilityReport | None]:
        """(severity 0 right / 1 default options only / 2 stands, but an object was pushed
        from its photographed pose beyond the repair bounds / 3 fails validation, the objects
        to blame, the report under MuJoCo's defaults when it was stepped)."""
        _, xml_path, objects, stability, checks = result
        bad = set(_pushed_names(objects, estimates, names, cfg))
        if not stability.passed:
            moved = set(_moved_names(stability, cfg)) | set(checks.get("moved", []))
            return 3, bad | moved, None
        if bad:
            return 2, bad, None
        if default_check is None:
            return 0, set(), None
        under_defaults = default_check(xml_path)  # the all-carving scene is judged the same way
        if not under_defaults.passed:
            return 1, set(_moved_names(under_defaults, cfg)), under_defaults
        return 0, set(), under_defaults

    learned = {n for n, o in zip(names, perceived.objects) if o.carved is not None}
    result = (perceived, *first)
    if not learned:  # nothing to revert (a geometric build pays for no extra check)
        return result, None
    severity, bad, report = problems(result, perceived.objects)
    if severity == 0:
        return result, report
    best, best_severity, best_report, best_files = result, severity, report, keep()
    with_primitive = {o.name for o in first[1] if o.geometry.primitive is not None}
    attempts = [(_to_hulls, bad & with_primitive, "primitive_fallback"),
                (_to_carving, bad & learned, "carving_fallback")]
    if learned != bad & learned:
        attempts.append((_to_carving, learned, "carving_fallback"))
    for convert, revert, key in attempts:
        if not revert:
            continue
        estimates = [convert(o) if n in revert else o for n, o in zip(names, perceived.objects)]
        result = assemble(dataclasses.replace(perceived, objects=estimates))
        result[4][key] = sorted(revert)
        severity, _, report = problems(result, estimates)
        if severity < best_severity:
            best, best_severity, best_report = result, severity, report
            if severity > 0:  # a later attempt may be written over it
                best_files = keep()
        if severity == 0:
            break
    if best is not result:  # the files on disk are the last attempt's: the best goes back
        put_back(best_files)
    return best, best_report


def _pushed_names(objects: list, estimates: list, names: list[str], cfg: BuildConfig
                  ) -> list[str]:
    """Objects the overlap resolution moved from their photographed box pose beyond the
    repair bounds."""
    from real2sim.scene_report import displacement_from_photo
    by_name = dict(zip(names, estimates))
    out = []
    for obj in objects:
        moved = displacement_from_photo(by_name[obj.name].box.table_from_box(),
                                        obj.table_from_body)
        if (moved["translation_m"] > cfg.validation.repair_max_translation_m
                or moved["rotation_deg"] > cfg.validation.repair_max_rotation_deg):
            out.append(obj.name)
    return out


def _shell_axis(obj) -> tuple[np.ndarray, np.ndarray] | None:
    """A hollowed container's axis (point, direction) in its box frame, else None."""
    if obj.hollow_axis is None:
        return None
    box_from_table = np.linalg.inv(obj.box.table_from_box())
    point, axis = obj.hollow_axis
    return (transform_points(box_from_table, point[None])[0], box_from_table[:3, :3] @ axis)


def _to_hulls(obj):
    """A copy of an ObjectEstimate whose geometry is written as hulls, never a primitive."""
    return dataclasses.replace(obj, flags=sorted(set(obj.flags) | {PRIMITIVE_FALLBACK}))


def _to_carving(obj):
    """A copy of an ObjectEstimate with the box and grid its learned completion replaced."""
    box, grid = obj.carved
    flags = sorted((set(obj.flags) - {"learned_completion"}) | {CARVING_FALLBACK})
    return dataclasses.replace(obj, box=box, grid=grid, latent=None, flags=flags, carved=None)


def _moved_names(stability: StabilityReport, cfg: BuildConfig) -> list[str]:
    """Objects whose settle moved them beyond the validation bounds."""
    return sorted(name for name in stability.translation_m
                  if not (stability.translation_m[name] < cfg.validation.max_translation_m
                          and stability.rotation_deg[name] < cfg.validation.max_rotation_deg))


def _scene_objects(perception, cfg: BuildConfig, timer: _Timer, memo: dict | None = None):
    """(SceneObjects at their photographed box poses with geometry, lifted out of the table
    and with deep overlaps cut away; perception with its static parts cut the same way).
    memo: geometry already built in this build, by (id of the ObjectEstimate, name); the
    carving fallback rebuilds a scene in which most estimates did not change."""
    from real2sim.scene_report import object_names
    from real2sim.sim.scene import SceneObject

    names = object_names(len(perception.objects))
    params = [cfg.scene.object_params(name, i) for i, name in enumerate(names)]
    memo = {} if memo is None else memo
    keys = [(id(o), name) for o, name in zip(perception.objects, names)]
    todo = [i for i, key in enumerate(keys) if key not in memo]
    with timer.stage("geometry"):
        from real2sim.geometry.object import build_objects_geometry
        built = build_objects_geometry(
            [perception.objects[i].grid for i in todo], [names[i] for i in todo], cfg.mesh,
            cfg.decomposition, [params[i][0] for i in todo], cfg.collision,
            [transform_points(np.linalg.inv(perception.objects[i].box.table_from_box()),
                              perception.objects[i].points_table) for i in todo],
            [PRIMITIVE_FALLBACK not in perception.objects[i].flags for i in todo],
            perception.table.noise_m, [_shell_axis(perception.objects[i]) for i in todo])
    for i, geometry in zip(todo, built):  # the estimate is kept so its id is not reused
        memo[keys[i]] = (perception.objects[i], geometry)
    geometries = [memo[key][1] for key in keys]
    objects = [SceneObject(name=name, table_from_body=obj.box.table_from_box(),
                           geometry=geom, rgba=_rgba(obj), flags=sorted(set(obj.flags + geom.flags)),
                           friction=None if friction == cfg.scene.friction else friction)
               for name, obj, geom, (_, friction) in zip(names, perception.objects, geometries,
                                                         params)]
    with timer.stage("trim"):
        from real2sim.sim.overlap import lift_out_of_table  # the first import of MuJoCo
        from real2sim.sim.trim import trim_overlaps
        objects, statics = trim_overlaps(lift_out_of_table(objects, cfg.scene), perception.table,
                                         cfg.scene, perception.statics,
                                         [obj.points_table for obj in perception.objects],
                                         cfg.collision)
    return objects, dataclasses.replace(perception, statics=statics)


def _validate(xml_path: Path, objects: list, write: Callable, cfg: BuildConfig,
              scene_from_table, timer: _Timer, ahead=None
              ) -> tuple[Path, list, StabilityReport, dict]:
    """Settle check, then --settle or the bounded repair; returns the scene as written and
    the checks merged into scene.json's "validation" (the push test runs once, on the scene
    the carving fallback keeps). ahead: a ChecksAhead, started on the scene first."""
    with timer.stage("validation"):
        from real2sim.sim.stability import check_stability
        if ahead is not None and not cfg.validation.settle:  # --settle rewrites it at once
            ahead.start(xml_path)
        stability = check_stability(xml_path, cfg.validation)
    checks: dict = {"repaired": False}
    if cfg.validation.settle:
        from real2sim.sim.stability import apply_settled_poses
        with timer.stage("settle"):
            objects = apply_settled_poses(objects, stability, scene_from_table)
            xml_path, objects = write(objects=objects, as_placed=True)
            stability = check_stability(xml_path, cfg.validation)
    elif cfg.validation.repair and not stability.passed:
        with timer.stage("repair"):
            xml_path, objects, stability, checks = _repair(xml_path, objects, stability, write,
                                                           cfg, scene_from_table)
    return xml_path, objects, stability, checks


def _build_warnings(stability: StabilityReport, checks: dict) -> list[str]:
    warnings = [] if stability.passed else ["scene did not pass validation (see scene.json)"]
    if not checks.get("push", {}).get("passed", True):
        warnings.append("scene did not pass the push test (see scene.json 'validation.push')")
    if not checks.get("default_options", {}).get("passed", True):
        warnings.append("scene stands only with its own physics options, not MuJoCo's defaults "
                        "(see scene.json 'validation.default_options' and docs/robots.md)")
    return warnings


def _repair(xml_path: Path, objects: list, stability: StabilityReport, write: Callable,
            cfg: BuildConfig, scene_from_table) -> tuple[Path, list, StabilityReport, dict]:
    """Bounded repair of a scene that moved in validation (sim/repair.py): a damped settle
    whose moves stay within the bounds is written as it came to rest (bases and pads kept)
    and re-validated; when that fails, the settled poses are placed again (overlaps,
    supports, bases and pads derived anew at them: a top-heavy object on a small box that
    the damping only slowed stood so in heldout clutter scene 71) and re-validated.
    Otherwise the written scene stays as it was and the objects that moved are named in the
    returned checks ({"repaired", "repair_failed", "moved"})."""
    import dataclasses

    from real2sim.sim.repair import settle_bounded
    from real2sim.sim.stability import apply_settled_poses, check_stability

    moving = _moved_names(stability, cfg)
    settled = settle_bounded(xml_path, cfg.validation)
    if settled.within_bounds:
        repaired = [dataclasses.replace(o, repair_table=(settled.translation_m.get(o.name, 0.0),
                                                         settled.rotation_deg.get(o.name, 0.0)))
                    for o in apply_settled_poses(objects, settled, scene_from_table)]
        for as_placed in (True, False):
            new_xml, written = write(objects=repaired, as_placed=as_placed)
            again = check_stability(new_xml, cfg.validation)
            if again.passed:
                return new_xml, written, again, {"repaired": True, "moved": moving}
        xml_path, objects = write(objects=objects, as_placed=True)  # the photographed poses
    return xml_path, objects, stability, {"repaired": False, "repair_failed": True,
                                          "moved": sorted(set(moving) | set(settled.moved))}


def _render_outputs(xml_path, frame, perception, objects, cfg, out_dir, timer) -> dict:
    """Fidelity numbers and preview.png from one load and one renderer of scene.xml."""
    from real2sim.errors import SimulationError
    fidelity: dict = {}
    try:
        from real2sim.sim.render import render_input_views
        with timer.stage("render"):
            height, width = frame.depth_m.shape
            views = render_input_views(xml_path, width, height, color=cfg.render.preview,
                                       depth=cfg.render.fidelity)
        if cfg.render.fidelity:
            from real2sim.sim.fidelity import fidelity_of_views
            with timer.stage("fidelity"):
                scene_from_table = scene_from_table_frame(frame, perception.table)
                points_scene = [transform_points(scene_from_table, o.points_table)
                                for o in perception.objects]
                fidelity = fidelity_of_views(views, frame.depth_m, points_scene)
        if cfg.render.preview:
            from real2sim.sim.render import write_preview
            with timer.stage("preview"):
                write_preview(frame.color, perception.labels, views.rgb,
                              out_dir / "preview.png")
    except SimulationError as exc:
        # A view that cannot be made (no input_camera in a user's model) leaves a valid scene.
        fidelity = {**fidelity, "render_error": str(exc)}
    return fidelity


def _write_json(path: Path, data: dict) -> None:
    path.write_text(format_json(data))


def build_scene(color_path: Path, depth_path: Path, out_dir: Path, cfg: BuildConfig,
                camera: str | None = None, extrinsics: str | None = None,
                depth_scale: float | None = None, overwrite: bool = False,
                progress: Progress | None = None, allow_empty: bool = False,
                robot=None) -> BuildResult:
    """Load the inputs and build into `out_dir` atomically: the folder appears complete or not
    at all, and an existing one is replaced only with `overwrite`. robot: a
    real2sim.sim.robot.RobotRequest to attach after validation (docs/robots.md), or None."""
    from real2sim.io.atomic import atomic_output_dir
    from real2sim.io.frame import load_frame

    from real2sim.errors import OutputError
    from real2sim.geometry.primitives import check_collision_config
    resolve_backend(cfg.backend)  # fail on a bad name, collision mode or number first
    check_collision_config(cfg.collision)
    check_build_numbers(cfg)
    if robot is not None:
        from real2sim.sim.robot_scene import check_robot_request
        check_robot_request(robot)  # a bad robot file fails before perception
    if Path(out_dir).exists() and not overwrite:
        raise OutputError(f"{out_dir} exists; pass --overwrite to replace it or choose another --out")
    timer = _Timer(progress)
    with timer.stage("load"):
        frame = load_frame(Path(color_path), Path(depth_path), camera, extrinsics, cfg.input,
                           depth_scale=depth_scale)
    with atomic_output_dir(Path(out_dir), overwrite) as tmp:
        result = _build_into(frame, cfg, Path(tmp), progress, allow_empty, robot)
        result.timings_s = {**timer.timings, **result.timings_s}
        _write_json(Path(tmp) / "timings.json", {"timings_s": result.timings_s})
    result.out_dir = Path(out_dir)
    return result
