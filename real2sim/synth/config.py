"""SynthConfig: every knob of synthetic scene generation, with unit, range and why.

Kept here (not in real2sim/config.py) because only the generator uses it; it is written
verbatim into dataset.json so a data set documents how it was made.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from real2sim.config import config_from_dict
from real2sim.errors import ConfigError

SHAPE_FAMILIES = ("box", "cylinder", "sphere", "ellipsoid", "capsule", "cone", "cup",
                  "l_shape", "t_shape")


@dataclass(frozen=True)
class SynthConfig:
    # --- objects ---
    min_objects: int = 2  # objects per scene, at least; >= 1 (the paper uses 2-4)
    max_objects: int = 4  # objects per scene, at most; >= min_objects
    shape_families: tuple[str, ...] = SHAPE_FAMILIES  # procedural families drawn uniformly
    meshes_dir: str = ""  # folder of OBJ/STL "seen objects" (e.g. YCB scans); "" = none
    mesh_fraction: float = 0.5  # share of objects drawn from meshes_dir when it is set; [0, 1]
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
    distance_range_m: tuple[float, float] = (0.5, 0.9)  # camera to table centre
    elevation_range_deg: tuple[float, float] = (30.0, 60.0)  # viewing angle below horizontal
    azimuth_jitter_deg: float = 20.0  # views are spread evenly in azimuth, then jittered
    target_jitter_m: float = 0.03  # cameras look at the table centre, +- this in x and y
    color_noise_std: float = 2.0  # sensor noise of the colour image, 8-bit levels
    # --- depth noise (RealSense-like), each part switchable ---
    noise_axial: bool = True  # Gaussian noise with std = axial_coeff * depth^2
    axial_coeff_per_m: float = 0.0025  # std per m^2: 1.2 mm at 0.7 m (D435 ~ 1-2 % at 2 m)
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
        if unknown or (not self.shape_families and not self.meshes_dir):
            raise ConfigError(f"synth.shape_families: unknown or empty {list(unknown)}; valid: "
                              f"{', '.join(SHAPE_FAMILIES)}")
        if not 0.0 <= self.mesh_fraction <= 1.0:
            raise ConfigError(f"synth.mesh_fraction={self.mesh_fraction}; must be in [0, 1]")
        if self.width < 16 or self.height < 16:
            raise ConfigError(f"synth: image {self.width}x{self.height} too small; use >= 16")
        if not 0 <= self.png_compress_level <= 9:
            raise ConfigError(f"synth.png_compress_level={self.png_compress_level}; use 0-9")
        if self.workers < 1:
            raise ConfigError(f"synth.workers={self.workers}; use 1 or more")
        return self

    def to_dict(self) -> dict:
        """Plain dict (tuples as lists) for dataset.json."""
        return {k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> "SynthConfig":
        """Inverse of to_dict; unknown keys raise ConfigError."""
        return config_from_dict(cls, data, where="synth config")
