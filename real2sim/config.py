"""Configuration: one frozen dataclass per stage, defaults here, overridable by a TOML file.

Each field's comment gives its unit, range and why the default was chosen.
"""
from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from real2sim.errors import ConfigError


@dataclass(frozen=True)
class InputConfig:
    depth_scale: float = 0.001  # metres per depth unit of a 16-bit PNG; (0, 1]; RealSense default
    min_depth_m: float = 0.1  # depth below this is invalid; RealSense minimum range
    max_depth_m: float = 3.0  # depth beyond this is background noise; tabletops are < 2 m
    max_image_side_px: int = 1280  # larger images are down-sampled by an integer factor to fit


@dataclass(frozen=True)
class PerceptionConfig:
    voxel_size_m: float = 0.004  # down-sampling voxel for plane fitting and denoising
    outlier_neighbours: int = 20  # open3d statistical outlier removal: neighbours
    outlier_std_ratio: float = 2.0  # open3d statistical outlier removal: std ratio
    plane_distance_m: float = 0.008  # RANSAC inlier distance for the support plane
    plane_iterations: int = 1000  # RANSAC iterations per candidate plane
    plane_candidates: int = 4  # planes tried when choosing the table among table/wall/floor
    min_table_fraction: float = 0.05  # a table plane holds at least this share of valid points
    above_table_min_m: float = 0.006  # object points lie at least this far above the table
    above_table_max_m: float = 0.5  # and at most this far (ignores shelves and people)
    cluster_distance_m: float = 0.012  # points closer than this may join one object
    colour_weight: float = 0.6  # weight of RGB distance (0..1 per channel) against metres
    # grid edges whose chroma (segment.chroma: colour without its brightness) differs more
    # are cut too (a colour-only cut); 0 = off. Black against red (RGB distance 0.72) passes
    # the RGB budget and a shadow does not change chroma. With the colour judge below, on
    # the 100 held-out scenes precision / recall 0.853 / 0.809 -> 0.868 / 0.842, whole builds
    # volume IoU 0.396 -> 0.417 (docs/results.md, "Session 18")
    chroma_cut: float = 0.6
    normal_break_deg: float = 50.0  # neighbouring points whose normals differ more are cut apart
    min_object_points: int = 150  # clusters smaller than this are noise (after down-sampling)
    min_object_size_m: float = 0.02  # clusters whose largest extent is below this are noise
    min_isolated_object_points: int = 50  # the lower bar of a cluster standing alone
    border_margin_px: int = 3  # objects touching the image border within this are flagged
    completion_voxel_m: float = 0.004  # voxel edge of each object's occupancy grid
    mirror_symmetry: bool = False  # also fill the mirror image about the box's vertical planes
    # empty the inside of open round containers (bowls, cups, plates) after completion, both
    # backends (perception/cavity.py); a carved or learned grid fills what the photo hides
    hollow_containers: bool = True
    # a hollowed container keeps its material within this many voxels of its air (a 2-4 mm
    # shell is under a voxel); its foot under the floor stays. 0 keeps the completed wall
    container_wall_voxels: float = 2.5
    # an upright box's top at this percentile of its object's observed heights, not at the
    # top face's highest noisy return (perception/box_top.py); 100 keeps the fitted box. 99:
    # held-out centres 5.7 -> 5.5 mm, scenes standing under MuJoCo's default options too
    # 96 -> 98 of 99 (dev 95 -> 98), scenes repaired 4 -> 1; the carving fallback then finds
    # more all-carving scenes that stand, so 31 learned shapes revert instead of 17 (dev 31
    # instead of 41; docs/results.md, "Session 33")
    box_top_quantile: float = 99.0
    # fill the depth a dark or shiny object dropped from its own scattered returns that stand
    # above the support (perception/dropout.py)
    fill_dropout: bool = True
    # join the arcs of a thin ring lying on the support (a lid open side up) that the edge test
    # cuts apart where the wall is seen edge-on (perception/rings.py)
    ring_arcs: bool = True
    seed: int = 0  # RANSAC and sampling seed
    # "geometric" | "learned" | "fused": the edge test of the segmentation graph
    # (perception/segment.py; learned and fused add the head of model/seghead.py, docs/model.md)
    segmentation: str = "geometric"
    segmentation_checkpoint: str = "assets/models/segmentation_small.pt"  # repo-relative/absolute
    # split a component where two object-sized regions meet along edges that mostly fail the
    # edge test (perception/regions.py; geometric mode). Off: on the 100 held-out scenes it
    # trades precision for recall (0.83/0.71 -> 0.78/0.75; stacks 0.83/0.71 -> 0.78/0.80,
    # bins split their floor into false objects), docs/results.md "Session 7"
    split_leaks: bool = False
    # segment what lies on a bin's floor with the floor as its support
    # (perception/container_floor.py), instead of losing it in the excluded bin cluster
    container_floor_objects: bool = True
    # "rule" | "learned": which crease splits are undone (perception/creases.py); learned adds
    # the pair classifier of perception/crease_judge.py to the rule (docs/model.md). Learned:
    # on the 100 held-out scenes recall 0.71 -> 0.76, volume IoU 0.34 -> 0.37, 98 -> 99 %
    # stable (docs/results.md, "Session 11")
    crease_join: str = "learned"
    crease_join_weights: str = "assets/models/crease_judge.npz"  # repo-relative or absolute
    # "off" | "learned": join two components that border along colour-only cuts when the
    # crease judge's MLP, trained on such pairs (with the chroma cut on), finds them one
    # object (perception/colour_joins.py, docs/model.md). Without the chroma cut it was off
    # by default (whole builds 98 -> 97 stable, docs/results.md "Session 15"); with it the
    # two together give all 100 held-out builds lower DHD and higher volume IoU and
    # mIoU@0.5 at the same stability ("Session 18")
    colour_join: str = "learned"
    colour_join_weights: str = "assets/models/colour_judge.npz"  # repo-relative or absolute
    # "off" | "learned": join two components that border along depth steps (one object
    # hiding part of itself) when the judge's MLP, trained on such pairs, finds them one
    # object (perception/depth_joins.py, docs/model.md). Learned: on the 100 held-out
    # scenes precision 0.908 -> 0.921 at the same recall, mIoU@0.5 0.624 -> 0.633, the same
    # stability (docs/results.md, "Session 25")
    depth_join: str = "learned"
    depth_join_weights: str = "assets/models/depth_judge.npz"  # repo-relative or absolute


@dataclass(frozen=True)
class MeshConfig:
    iso_level: float = 0.5  # occupancy threshold phi_T for marching cubes
    occupancy_blur_voxels: float = 1.0  # Gaussian sigma on the grid before marching cubes;
    # removes carving noise so CoACD needs ~10x fewer cuts (docs/decomposition.md); 0 = off
    # thin sheets (a plate's floor) the blur erases are put back when their patch covers this
    # many m^2 (about a 5.5 cm disc); smaller patches are noise on solids. 0 = never
    sheet_min_area_m2: float = 0.003
    smooth_iterations: int = 2  # Taubin shrink+inflate pairs after marching cubes; more dents flat faces
    max_faces: int = 2000  # visual mesh face budget after simplification; 0 or less: none
    min_volume_m3: float = 1e-7  # meshes smaller than this are rejected (a flake, not an object)


@dataclass(frozen=True)
class DecompositionConfig:
    """Mirrors CoACD's own arguments (coacd.run_coacd) one to one, plus how we run it
    (single_hull_fill, workers, cache_dir)."""

    threshold: float = 0.08  # CoACD concavity, bbox-relative (default 0.05); docs/decomposition.md
    max_convex_hull: int = 16  # cap on parts per object; -1 no cap; measured enough on blurred grids
    preprocess_mode: str = "off"  # "auto" | "on" | "off"; our meshes are already manifold
    preprocess_resolution: int = 50  # CoACD default
    resolution: int = 300  # CoACD sampling resolution (default 2000); docs/decomposition.md
    mcts_nodes: int = 20  # CoACD default
    mcts_iterations: int = 40  # CoACD default 150; 40: 70 % of the CPU of 60, same quality (docs)
    mcts_max_depth: int = 2  # CoACD default 3
    pca: bool = False  # CoACD default
    merge: bool = True  # CoACD default
    decimate: bool = False  # CoACD's own hull decimation loses up to 8 % volume; we cap instead
    max_ch_vertex: int = 128  # hull vertex cap (farthest-point subset, always applied)
    extrude: bool = False  # CoACD default
    extrude_margin: float = 0.01  # CoACD default
    apx_mode: str = "ch"  # CoACD default
    seed: int = 0  # CoACD's own random seed, fixed for determinism
    real_metric: bool = False  # CoACD >= 1.0.9: True reads `threshold` as metres, not bbox-relative
    # Not CoACD's: a mesh filling at least this share of its convex hull is that one hull (CoACD
    # would cut it into near-copies of it, at 0.2-1 s an object); 1.0 or more: always CoACD.
    single_hull_fill: float = 0.97
    workers: int = 2  # parallel processes over objects; 1 runs in-process
    cache_dir: str = ""  # content-hash cache of decompositions; "" uses ~/.cache/real2sim


@dataclass(frozen=True)
class CollisionConfig:
    mode: str = "auto"  # "auto": a primitive where it fits, else hulls | "primitive" | "mesh"
    # A primitive fits when the completed mesh's surface is this close to it (RMS, m; loose:
    # the completion's hidden side is a guess, and a can's fitted cylinder is often nearer the
    # truth than the mesh it is compared with) ...
    max_rms_m: float = 0.005
    # ... the observed points are this close to it (median and 90th percentile, m; sensor
    # noise and bled pixels stay under these, a can's side on a box, a gable or a handle
    # does not) ...
    max_observed_median_m: float = 0.0015
    max_observed_p90_m: float = 0.004
    max_volume_rtol: float = 0.15  # ... and its volume is within this fraction of the mesh's
    # The two observed-point bars rise to this many times the support plane's own residual
    # (median, 90th percentile; TablePlane.noise_m) where the camera is noisier than they
    # assume: a stereo camera's noise grows with depth squared (about 1.7 mm median at 1 m),
    # and a true box is no closer to its points than the table to its plane. 0: fixed bars.
    # 1.5 on the held-out scenes: 28 -> 37 of 107 boxes and cylinders get their primitive,
    # the 24 objects it changes gain 0.02-0.06 volume IoU on average; 2.0 adds 8 more that
    # lose 0.05-0.13 (docs/results.md, "Session 16").
    noise_scale: float = 1.5
    # A container perception hollowed (perception.hollow_containers) is written as "shell":
    # convex wedges of its wall and floor cut about its axis (geometry/shell.py), at most
    # shell_max_parts; or "coacd" as any other object. On 40 hollowed dev objects: volume
    # IoU with the visual mesh 0.92 against CoACD's 0.88, 15 % of the inside filled against
    # 22 %, 0.96 s against 2.57 s (docs/results.md, "Session 28").
    container_parts: str = "shell"
    shell_max_parts: int = 48


@dataclass(frozen=True)
class SceneConfig:
    density_kg_m3: float = 500.0  # mass = density x watertight volume; household objects 200-1200
    friction: float = 0.8  # sliding friction of objects and table; wood/cardboard
    table_thickness_m: float = 0.04  # the static table box's thickness
    timestep_s: float = 0.002  # MuJoCo timestep
    integrator: str = "implicitfast"  # stable for stiff resting contact
    cone: str = "elliptic"  # elliptic cones reduce creep of resting objects
    impratio: float = 10.0  # with elliptic cones, makes friction harder (less slip)
    noslip_iterations: int = 0  # 0: noslip off; its post-pass costs time and is not needed here
    overlap_tolerance_m: float = 0.001  # remaining interpenetration allowed after resolution
    # Per object, by MJCF name ("object_01") or index ("1"): {"density_kg_m3", "friction"};
    # TOML: [scene.objects.object_01] density_kg_m3 = 900. Unset values use the two above.
    objects: dict = field(default_factory=dict)

    def object_params(self, name: str, index: int) -> tuple[float, float]:
        """(density kg/m^3, friction) of object `name` (scene index `index`); a name entry
        wins over an index entry, both over the scene-wide defaults."""
        params = {"density_kg_m3": self.density_kg_m3, "friction": self.friction}
        for key in (str(index), name):
            entry = self.objects.get(key, {})
            if not isinstance(entry, dict) or set(entry) - set(params):
                raise ConfigError(f"scene.objects.{key} = {entry!r}: expected a table with "
                                  "density_kg_m3 and/or friction")
            params.update({k: float(v) for k, v in entry.items()})
        return params["density_kg_m3"], params["friction"]


@dataclass(frozen=True)
class ValidationConfig:
    seconds: float = 2.0  # simulated duration of the settle check
    max_translation_m: float = 0.01  # an object moving more fails the scene
    max_rotation_deg: float = 5.0  # an object turning more fails the scene
    settle: bool = False  # write the settled poses instead of the raw ones
    repair: bool = True  # a scene that moves gets a bounded damped settle and is re-validated
    repair_seconds: float = 1.0  # simulated duration of that settle
    repair_max_translation_m: float = 0.01  # the repair may move an object at most this far
    repair_max_rotation_deg: float = 5.0  # and turn it at most this much
    push_test: bool = True  # give every object a small horizontal push; it must not explode
    push_speed_m_s: float = 0.05  # the push: this velocity along the scene's +x
    push_seconds: float = 0.5  # simulated duration after the push
    # also step the scene under MuJoCo's default options (what our bodies get inside a host
    # scene: MjSpec.attach keeps the host's options); scene.json validation.default_options
    default_options: bool = True
    # learned objects that move under MuJoCo's default options are rebuilt from their carving
    # (pipeline._carving_fallback; needs default_options). Costs a rebuild where it acts: the
    # bundled example 9.8 s instead of 7.3 s (docs/benchmarks.md)
    revert_on_default_options: bool = True


@dataclass(frozen=True)
class RenderConfig:
    preview: bool = True  # write preview.png (ray-cast by MuJoCo, no OpenGL: sim/raycast.py)
    fidelity: bool = True  # ray-cast depth from input_camera and compare with the input


@dataclass(frozen=True)
class ModelConfig:
    checkpoint: str = "assets/models/dreamup3d_small.pt"  # relative to the repo or absolute
    # the per-object completion net of the dreamup3d_completion backend (model/completion.py)
    # (.npz from `real2sim export-completion`, or a training checkpoint .pt, read via torch)
    completion_checkpoint: str = "assets/models/dreamup3d_completion.npz"
    # "auto" (NumPy, no torch import; torch for model.device = "cuda") | "numpy" | "torch"
    # (model/completion_backend.py)
    completion_runtime: str = "auto"
    # empty the learned grid where the camera saw through (model/completion_backend.py)
    empty_seen_free: bool = True
    device: str = "auto"  # "auto" | "cpu" | "cuda"


@dataclass(frozen=True)
class BuildConfig:
    # see real2sim.pipeline.BACKENDS; the default was chosen by the per-layout table of
    # docs/results.md (learned completion over the geometric segmentation and carving)
    backend: str = "dreamup3d_completion"
    seed: int = 0  # global seed for every random choice of the build
    input: InputConfig = field(default_factory=InputConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    mesh: MeshConfig = field(default_factory=MeshConfig)
    decomposition: DecompositionConfig = field(default_factory=DecompositionConfig)
    collision: CollisionConfig = field(default_factory=CollisionConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    validation: ValidationConfig = field(default_factory=ValidationConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    model: ModelConfig = field(default_factory=ModelConfig)


def fast_config(cfg: BuildConfig) -> BuildConfig:
    """`--fast`: the geometric backend (no torch import or forward pass), fewer, coarser
    convex parts, a shorter settle check, no preview render. Measured in docs/benchmarks.md."""
    return dataclasses.replace(
        cfg, backend="geometric",
        # In-process: at this size a worker's start-up costs more than it saves.
        decomposition=dataclasses.replace(cfg.decomposition, threshold=0.12, max_convex_hull=8,
                                          mcts_iterations=30, mcts_max_depth=2, workers=1),
        mesh=dataclasses.replace(cfg.mesh, max_faces=800),
        validation=dataclasses.replace(cfg.validation, seconds=1.0),
        render=dataclasses.replace(cfg.render, preview=False),
    )


# SceneConfig numbers MuJoCo would take without complaint although no scene has them: a
# negative friction is written as friction="-2" and the scene even settles.
_POSITIVE_SCENE_FIELDS = ("density_kg_m3", "timestep_s", "table_thickness_m", "impratio")
_NON_NEGATIVE_SCENE_FIELDS = ("friction", "noslip_iterations", "overlap_tolerance_m")


def is_finite_number(value: Any) -> bool:
    """An int or float (a bool is not), finite: what a TOML number in a config must be."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_number(where: str, value: Any, positive: bool, hint: str,
                  upper: float | None = None) -> None:
    """ConfigError unless value is a finite number > 0 (positive) or >= 0, and <= upper."""
    ok = is_finite_number(value) and (value > 0 if positive else value >= 0)
    if not ok or (upper is not None and value > upper):
        bound = ("> 0" if positive else ">= 0") + ("" if upper is None else f" and <= {upper:g}")
        raise ConfigError(f"{where} = {value!r}: must be a number {bound}{hint}")


def check_scene_config(cfg: SceneConfig) -> None:
    """Raise ConfigError for a scene-wide or per-object (scene.objects) density or friction,
    or a physics number, that is not a finite number in its range; called before any work."""
    hints = {"density_kg_m3": " (kg/m^3; household objects 200-1200)",
             "friction": " (sliding friction; wood and cardboard about 0.5-0.9)"}
    for key in _POSITIVE_SCENE_FIELDS + _NON_NEGATIVE_SCENE_FIELDS:
        _check_number(f"scene.{key}", getattr(cfg, key), key in _POSITIVE_SCENE_FIELDS,
                      hints.get(key, ""))
    for name, entry in cfg.objects.items():
        if not isinstance(entry, dict):
            continue  # object_params names the malformed entry
        for key in ("density_kg_m3", "friction"):
            if key in entry:
                _check_number(f"scene.objects.{name}.{key}", entry[key],
                              key == "density_kg_m3", hints[key])


# Lengths and bounds that have no meaning at zero or below, and one angle: a voxel edge of 0
# ended in "internal error (ValueError: negative dimensions ...)", a down-sampling voxel of 0
# in "no table plane found", a negative validation bound passed every scene's check silently.
# (section, field, must be > 0 (else >= 0), upper bound or None)
_RANGE_FIELDS = (
    ("perception", "voxel_size_m", True, None),
    ("perception", "completion_voxel_m", True, None),
    ("perception", "plane_distance_m", True, None),
    ("perception", "cluster_distance_m", True, None),
    ("perception", "normal_break_deg", True, 180.0),
    ("perception", "container_wall_voxels", False, None),
    ("perception", "box_top_quantile", True, 100.0),
    ("mesh", "sheet_min_area_m2", False, None),
    ("validation", "max_translation_m", True, None),
    ("validation", "max_rotation_deg", True, None),
    ("validation", "repair_seconds", True, None),
    ("validation", "repair_max_translation_m", False, None),
    ("validation", "repair_max_rotation_deg", False, None),
    ("validation", "push_speed_m_s", False, None),
    ("validation", "push_seconds", True, None),
)


def check_build_numbers(cfg: BuildConfig) -> None:
    """check_scene_config, and the perception and validation lengths, bounds and angle of
    _RANGE_FIELDS: ConfigError (one line) for a value out of its range; called before any
    work."""
    check_scene_config(cfg.scene)
    for section, key, positive, upper in _RANGE_FIELDS:
        part = getattr(cfg, section)
        default = next(f.default for f in fields(part) if f.name == key)
        _check_number(f"{section}.{key}", getattr(part, key), positive, f" (default {default})",
                      upper)


def config_to_dict(cfg: Any) -> dict:
    """Plain nested dict of a config dataclass (for JSON next to every output)."""
    return dataclasses.asdict(cfg)


def _apply(cls: type, base: Any, overrides: dict, where: str) -> Any:
    if not isinstance(overrides, dict):
        raise ConfigError(f"{where}: expected a table of {cls.__name__} keys, got {overrides!r}")
    known = {f.name: f for f in fields(cls)}
    changes = {}
    for key, value in overrides.items():
        if key not in known:
            raise ConfigError(
                f"{where}: unknown key '{key}'; valid keys: {', '.join(sorted(known))}")
        current = getattr(base, key)
        if is_dataclass(current):
            if not isinstance(value, dict):
                raise ConfigError(f"{where}.{key}: expected a table, got {value!r}")
            changes[key] = _apply(type(current), current, value, f"{where}.{key}")
        elif isinstance(current, tuple):
            if not isinstance(value, (list, tuple)):
                raise ConfigError(f"{where}.{key}: expected a list, got {value!r}")
            changes[key] = tuple(value)
        else:
            if isinstance(current, bool) != isinstance(value, bool) or (
                    isinstance(current, (int, float)) and not isinstance(value, (int, float))) or (
                    isinstance(current, str) and not isinstance(value, str)):
                raise ConfigError(
                    f"{where}.{key}: expected {type(current).__name__}, got {value!r}")
            changes[key] = type(current)(value) if not isinstance(current, bool) else value
    return dataclasses.replace(base, **changes)


def merge_config(base: Any, overrides: dict, where: str = "config") -> Any:
    """Return `base` with nested `overrides` applied; unknown keys raise ConfigError."""
    return _apply(type(base), base, overrides, where)


def config_from_dict(cls: type, data: dict, where: str = "config") -> Any:
    """The one dict-to-config loader: `cls()` defaults with nested `data` applied (TOML
    tables, JSON written by config_to_dict, checkpoint configs); an unknown key raises
    ConfigError naming it and the valid keys, a wrongly typed value names the expected type."""
    return merge_config(cls(), data, where)


def load_config(path: str | Path | None, base: Any = None) -> Any:
    """Read a TOML or JSON file of overrides on top of `base` (default BuildConfig())."""
    base = BuildConfig() if base is None else base
    if path is None:
        return base
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config file ({exc.strerror})") from None
    try:
        data = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: not valid {path.suffix.lstrip('.') or 'TOML'}: {exc}") from None
    return merge_config(base, data, where=str(path))


def resolve_checkpoint(path: str) -> Path:
    """A config's model path (weights named in the config): absolute as given; relative, the
    repository's file when it exists (the shipped assets/), else relative to the working
    directory. Torch-free, so a build that runs the NumPy models never imports torch to
    locate its weights."""
    p = Path(path)
    if not p.is_absolute():
        repo = Path(__file__).resolve().parents[1]
        p = (repo / p) if (repo / p).exists() else p.resolve()
    return p
