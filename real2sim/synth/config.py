"""SynthConfig: every knob of synthetic scene generation, with unit, range and why.

Kept here (not in real2sim/config.py) because only the generator uses it; it is written
verbatim into dataset.json so a data set documents how it was made.
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

from real2sim.config import config_from_dict, is_finite_number
from real2sim.errors import ConfigError

SHAPE_FAMILIES = ("box", "cylinder", "sphere", "ellipsoid", "capsule", "cone", "cup",
                  "l_shape", "t_shape")
THIN_FAMILIES = ("book", "phone", "plate", "lid", "marker", "scissors")  # 5-15 mm tall
LAYOUTS = ("sparse", "clutter", "stack", "bin", "edge")  # "mixed" draws one of these per scene
SENSORS = ("d415", "d435", "l515", "azure_kinect", "xtion", "d435_1280x720")  # synth/sensors.py
MATERIALS = ("solid", "native", "pattern", "table", "dark", "shiny")  # synth/appearance.py
# Mesh folders used when neither --meshes nor the config names any: a user points this at
# their library once instead of repeating the flag (nothing outside the repository is assumed).
MESHES_ENV = "REAL2SIM_MESHES"


def meshes_dirs_from_env(environ=os.environ) -> tuple[str, ...]:
    """The folders in $REAL2SIM_MESHES (separated by os.pathsep); () when unset or empty."""
    return tuple(d for d in environ.get(MESHES_ENV, "").split(os.pathsep) if d)


# SynthConfig's fixed-length number tuples (SynthConfig._validate_shapes), which of them are
# (low, high) ranges and which hold sizes that must be positive.
_NUMBER_TUPLES = ("clutter_objects", "bin_objects", "bin_wall_height_m", "spawn_half_extent_m",
                  "table_size_m", "distance_range_m", "elevation_range_deg", "hole_radius_px")
_RANGES = ("clutter_objects", "bin_objects", "bin_wall_height_m", "distance_range_m",
           "elevation_range_deg", "hole_radius_px")
_POSITIVE_TUPLES = ("spawn_half_extent_m", "table_size_m", "distance_range_m", "bin_wall_height_m")


@dataclass(frozen=True)
class SynthConfig:
    # --- objects ---
    min_objects: int = 2  # objects per scene, at least; >= 1 (the paper uses 2-4)
    max_objects: int = 4  # objects per scene, at most; >= min_objects
    shape_families: tuple[str, ...] = SHAPE_FAMILIES  # procedural families drawn uniformly
    meshes_dirs: tuple[str, ...] = ()  # folders of OBJ/STL meshes (YCB scans, meshes_extra
    # with its index.json); () = procedural only. Families are weighted by sqrt(members)
    mesh_fraction: float = 0.5  # unused since version 2 (family weights decide); kept for configs
    heldout_mesh_fraction: float = 0.25  # share of each family's meshes held out; [0, 0.9]
    split_seed: int = 0  # seed of the train/held-out mesh split; NOT the data seed, so train
    # and evaluation data sets made with different seeds share one split
    heldout_scene_fraction: float = 0.2  # share of scenes whose meshes are all held out; [0, 1]
    thin_fraction: float = 0.2  # chance that an object is thin and flat (5-15 mm); [0, 1]
    max_object_extent_m: float = 0.36  # library meshes larger than this are never drawn
    # --- layouts (synth/layouts.py) ---
    layout: str = "mixed"  # sparse | clutter | stack | bin | edge | mixed | "a,b,..." (cycle)
    layout_mix: tuple[float, ...] = (0.2, 0.25, 0.2, 0.15, 0.2)  # weights of LAYOUTS in mixed
    clutter_objects: tuple[int, int] = (6, 12)  # objects in a clutter scene
    bin_objects: tuple[int, int] = (3, 7)  # objects in a bin scene
    bin_wall_height_m: tuple[float, float] = (0.04, 0.15)  # bin wall height range
    layout_attempts: int = 4  # re-drops when a layout's claim (a stack, a touching pair) failed
    mesh_max_faces: int = 2000  # face budget of each library mesh after repair (file size)
    spawn_half_extent_m: tuple[float, float] = (0.16, 0.12)  # objects spawn within +-x, +-y
    # --- table ---
    table_size_m: tuple[float, float, float] = (1.0, 0.8, 0.04)  # sx, sy, thickness
    floor_below_m: float = 0.75  # the floor plane lies this far below the table top (background)
    # --- drop simulation (MuJoCo) ---
    timestep_s: float = 0.004  # larger than the builder's 2 ms: only the resting pose matters
    max_settle_s: float = 4.0  # give up waiting for rest after this long (pose still recorded)
    min_settle_s: float = 0.3  # never stop before this (objects are still falling)
    rest_hold_s: float = 0.2  # at rest: no body moved more than the two limits below within
    rest_translation_m: float = 0.001  # ... this window (a pose window, not velocities: hull
    rest_rotation_rad: float = 0.01  # ... contacts jitter at ~0.3 rad/s without going anywhere)
    drop_gap_m: float = 0.01  # spawn gap above the table / the objects below, before falling
    redrop_attempts: int = 4  # new spawns tried when too many objects fell off the table
    density_kg_m3: float = 500.0  # object density; household objects 200-1200
    friction: float = 0.8  # sliding friction of objects and table
    # --- cameras ---
    width: int = 640  # image width, pixels (RealSense D435 colour/depth at 640x480)
    height: int = 480  # image height, pixels
    fx: float = 615.0  # focal lengths in pixels at 640x480 (D435 colour ~ 615)
    fy: float = 615.0
    sensors: tuple[str, ...] = SENSORS  # one drawn per scene; "custom" = width/height/fx/fy
    image_scale: float = 1.0  # sensor images scaled by this (tests use 0.25); (0, 1]
    distance_range_m: tuple[float, float] = (0.4, 1.2)  # camera to table centre
    elevation_range_deg: tuple[float, float] = (30.0, 90.0)  # below horizontal; 90 = top-down
    roll_level_fraction: float = 0.5  # views with a near-level image (roll within +-jitter)
    roll_level_jitter_deg: float = 10.0  # the others draw roll uniformly over the full circle
    azimuth_jitter_deg: float = 20.0  # views are spread evenly in azimuth, then jittered
    target_jitter_m: float = 0.03  # cameras look at the table centre, +- this in x and y
    color_noise_std: float = 2.0  # sensor noise of the colour image, 8-bit levels
    # --- appearance (synth/appearance.py) ---
    material_mix: tuple[float, ...] = (0.3, 0.2, 0.2, 0.1, 0.12, 0.08)  # weights of MATERIALS
    # --- depth noise (RealSense-like), each part switchable ---
    noise_axial: bool = True  # Gaussian noise with std = axial_coeff * depth^2
    axial_coeff_per_m: float = 0.0025  # std per m^2: 1.2 mm at 0.7 m (D435 ~ 1-2 % at 2 m)
    axial_const_m: float = 0.0  # depth-independent std added to it (time-of-flight sensors)
    min_range_m: float = 0.0  # depth nearer than this reads 0 (sensor minimum range)
    noise_edges: bool = True  # dropped and flying pixels at depth discontinuities
    edge_jump_m: float = 0.015  # a neighbour farther than this (relative) marks an edge pixel
    edge_drop_prob: float = 0.5  # chance an edge pixel reads 0
    edge_flying_prob: float = 0.25  # chance an edge pixel reads a depth between the two sides
    noise_holes: bool = True  # random elliptical holes (specular / IR-absorbing patches)
    holes_per_image: float = 4.0  # Poisson mean number of holes at 640x480
    hole_radius_px: tuple[float, float] = (2.0, 9.0)  # hole semi-axis range at 640x480
    noise_quantise: bool = True  # snap to stereo disparity levels, then to whole millimetres
    disparity_step_px: float = 0.08  # D435 subpixel accuracy
    baseline_m: float = 0.05  # D435 stereo baseline
    # --- output ---
    png_compress_level: int = 1  # zlib level for PNGs; 1 is ~3x faster than 6, ~15 % larger
    workers: int = 2  # processes over scenes; 1 = in-process

    def validate(self) -> "SynthConfig":
        """Raise ConfigError naming the first bad field."""
        if not 1 <= self.min_objects <= self.max_objects <= 254:
            raise ConfigError(f"synth: min_objects={self.min_objects}, max_objects="
                              f"{self.max_objects}; need 1 <= min_objects <= max_objects <= 254")
        unknown = [f for f in self.shape_families if f not in SHAPE_FAMILIES]
        if unknown or (not self.shape_families and not self.meshes_dirs):
            raise ConfigError(f"synth.shape_families: unknown or empty {list(unknown)}; valid: "
                              f"{', '.join(SHAPE_FAMILIES)}")
        for name in ("mesh_fraction", "heldout_scene_fraction", "thin_fraction",
                     "roll_level_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"synth.{name}={getattr(self, name)}; must be in [0, 1]")
        if not 0.0 <= self.heldout_mesh_fraction <= 0.9:
            raise ConfigError(f"synth.heldout_mesh_fraction={self.heldout_mesh_fraction}; "
                              "must be in [0, 0.9]")
        names = self.layout.split(",")
        if any(n not in LAYOUTS for n in names) and self.layout != "mixed":
            raise ConfigError(f"synth.layout={self.layout!r}; valid: {', '.join(LAYOUTS)}, "
                              "mixed, or a comma-separated list of layouts")
        if len(self.layout_mix) != len(LAYOUTS) or min(self.layout_mix) < 0 \
                or sum(self.layout_mix) <= 0:
            raise ConfigError(f"synth.layout_mix={list(self.layout_mix)}; need {len(LAYOUTS)} "
                              f"non-negative weights for {', '.join(LAYOUTS)}")
        if len(self.material_mix) != len(MATERIALS) or min(self.material_mix) < 0 \
                or sum(self.material_mix) <= 0:
            raise ConfigError(f"synth.material_mix={list(self.material_mix)}; need "
                              f"{len(MATERIALS)} non-negative weights for {', '.join(MATERIALS)}")
        bad_sensors = [s for s in self.sensors if s not in (*SENSORS, "custom")]
        if bad_sensors or not self.sensors:
            raise ConfigError(f"synth.sensors: unknown or empty {bad_sensors}; valid: "
                              f"{', '.join(SENSORS)}, custom")
        if not 0.0 < self.image_scale <= 1.0:
            raise ConfigError(f"synth.image_scale={self.image_scale}; must be in (0, 1]")
        if self.width < 16 or self.height < 16:
            raise ConfigError(f"synth: image {self.width}x{self.height} too small; use >= 16")
        if not 0 <= self.png_compress_level <= 9:
            raise ConfigError(f"synth.png_compress_level={self.png_compress_level}; use 0-9")
        if self.workers < 1:
            raise ConfigError(f"synth.workers={self.workers}; use 1 or more")
        self._validate_shapes()
        return self

    def _validate_shapes(self) -> None:
        """Fixed-length number tuples have their length, ranges are low <= high, sizes and
        the timestep are > 0: table_size_m = [0, 0] had ended in an internal error."""
        for name in _NUMBER_TUPLES:
            value, default = getattr(self, name), getattr(SynthConfig, name)
            numbers = [v for v in value if is_finite_number(v)]
            if len(value) != len(default) or len(numbers) != len(default):
                raise ConfigError(f"synth.{name}={list(value)}; need {len(default)} numbers, "
                                  f"e.g. {list(default)}")
            if name in _RANGES and value[0] > value[1]:
                raise ConfigError(f"synth.{name}={list(value)}; need low <= high")
            if name in _POSITIVE_TUPLES and min(value) <= 0:
                raise ConfigError(f"synth.{name}={list(value)}; every value must be > 0")
        for name in ("fx", "fy", "timestep_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"synth.{name}={getattr(self, name)}; must be > 0")

    def to_dict(self) -> dict:
        """Plain dict (tuples as lists) for dataset.json."""
        return {k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> "SynthConfig":
        """Inverse of to_dict; unknown keys raise ConfigError."""
        return config_from_dict(cls, data, where="synth config")
