"""Sensor presets and camera poses of synthetic views.

A sensor preset gives the image size and focal length (colour-registered depth, OpenCV
pinhole) and its depth noise as overrides of SynthConfig's noise fields (synth/noise.py
reads them). Values are typical datasheet / literature figures, not calibrations:
- d415 / d435: active stereo, baselines 55 / 50 mm, subpixel 0.08 px (D415 is the more
  precise); d435_1280x720 is the D435 at 1280x720 (colour-registered, fx ~ 910).
- l515: LiDAR time of flight: no disparity steps, ~1.5 mm constant std, flying pixels at edges.
- azure_kinect: ToF, NFOV unbinned depth 640x576 (fx ~ 504), min range ~ 0.5 m, dark
  materials drop out, multipath blur at edges.
- xtion: structured light (Asus Xtion / Kinect v1 class), 75 mm baseline, 1/8 px steps,
  larger holes; min range ~ 0.5 m.
The camera distance of a scene is drawn no nearer than the sensor's min range + 0.15 m.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from real2sim.synth.config import SynthConfig
from real2sim.types import CameraIntrinsics


@dataclass(frozen=True)
class SensorModel:
    """name; width, height (pixels, before image_scale); fx, fy (pixels); noise: overrides of
    SynthConfig noise fields; dark_dropout: chance a dark-material pixel reads no depth."""

    name: str
    width: int
    height: int
    fx: float
    fy: float
    noise: dict = field(default_factory=dict)
    dark_dropout: float = 0.5


_STEREO = {"noise_quantise": True, "axial_const_m": 0.0}
_TOF = {"noise_quantise": False, "edge_drop_prob": 0.35, "edge_flying_prob": 0.45}
SENSOR_MODELS = {
    "d415": SensorModel("d415", 640, 480, 600.0, 600.0, {
        **_STEREO, "baseline_m": 0.055, "disparity_step_px": 0.08, "axial_coeff_per_m": 0.0018,
        "holes_per_image": 3.0, "min_range_m": 0.25}, dark_dropout=0.4),
    "d435": SensorModel("d435", 640, 480, 615.0, 615.0, {
        **_STEREO, "baseline_m": 0.050, "disparity_step_px": 0.08, "axial_coeff_per_m": 0.0025,
        "holes_per_image": 4.0, "min_range_m": 0.18}, dark_dropout=0.5),
    "d435_1280x720": SensorModel("d435_1280x720", 1280, 720, 910.0, 910.0, {
        **_STEREO, "baseline_m": 0.050, "disparity_step_px": 0.08, "axial_coeff_per_m": 0.0025,
        "holes_per_image": 4.0, "min_range_m": 0.28}, dark_dropout=0.5),
    "l515": SensorModel("l515", 640, 480, 605.0, 605.0, {
        **_TOF, "axial_coeff_per_m": 0.0008, "axial_const_m": 0.0015, "holes_per_image": 2.0,
        "min_range_m": 0.25}, dark_dropout=0.8),
    "azure_kinect": SensorModel("azure_kinect", 640, 576, 504.0, 504.0, {
        **_TOF, "axial_coeff_per_m": 0.0010, "axial_const_m": 0.0012, "holes_per_image": 2.0,
        "min_range_m": 0.45}, dark_dropout=0.8),
    "xtion": SensorModel("xtion", 640, 480, 570.0, 570.0, {
        **_STEREO, "baseline_m": 0.075, "disparity_step_px": 0.125, "axial_coeff_per_m": 0.0035,
        "holes_per_image": 7.0, "hole_radius_px": (3.0, 14.0), "edge_drop_prob": 0.65,
        "min_range_m": 0.45}, dark_dropout=0.6),
}


def sensor_model(name: str, cfg: SynthConfig) -> SensorModel:
    """The preset `name`, or "custom": cfg.width x cfg.height, cfg.fx/fy, cfg's own noise."""
    if name == "custom":
        return SensorModel("custom", cfg.width, cfg.height, cfg.fx * cfg.width / 640.0,
                           cfg.fy * cfg.height / 480.0)
    return SENSOR_MODELS[name]


def sensor_intrinsics(sensor: SensorModel, image_scale: float) -> CameraIntrinsics:
    """Pinhole intrinsics of the sensor scaled by image_scale, principal point at the centre."""
    width = max(16, int(round(sensor.width * image_scale)))
    height = max(16, int(round(sensor.height * image_scale)))
    fx, fy = sensor.fx * width / sensor.width, sensor.fy * height / sensor.height
    return CameraIntrinsics(fx, fy, (width - 1) / 2.0, (height - 1) / 2.0, width, height)


def sensor_noise_config(sensor: SensorModel, cfg: SynthConfig) -> SynthConfig:
    """cfg with the sensor's noise values (each noise switch of cfg still applies)."""
    overrides = dict(sensor.noise)
    if not cfg.noise_quantise:
        overrides.pop("noise_quantise", None)
    return dataclasses.replace(cfg, **overrides)


@dataclass(frozen=True)
class CameraSample:
    """table_from_cam: (4, 4) OpenCV camera pose in the table frame; the angles (radians)
    and distance (metres, eye to target) it was made from."""

    table_from_cam: np.ndarray
    azimuth_rad: float
    elevation_rad: float
    roll_rad: float
    distance_m: float


def sample_cameras(rng: np.random.Generator, n_views: int, cfg: SynthConfig,
                   min_distance_m: float = 0.0, target_offset_m: np.ndarray | None = None,
                   azimuth_offset_rad: float | None = None) -> list[CameraSample]:
    """Views spread evenly in azimuth (jittered), elevation uniform in elevation_range_deg
    (90 = straight down), distance uniform in distance_range_m (not nearer than
    min_distance_m), roll near level for roll_level_fraction of views, else uniform over the
    full circle. Cameras look at the table centre (+ target_offset_m, + jitter). The first
    view's azimuth is azimuth_offset_rad (+ jitter) when given."""
    offset = rng.uniform(0.0, 2 * np.pi) if azimuth_offset_rad is None else azimuth_offset_rad
    lo, hi = cfg.distance_range_m
    lo = min(max(lo, min_distance_m), hi)
    base = np.zeros(3) if target_offset_m is None else np.asarray(target_offset_m, float)
    samples = []
    for v in range(n_views):
        azimuth = offset + 2 * np.pi * v / n_views + np.deg2rad(
            rng.uniform(-cfg.azimuth_jitter_deg, cfg.azimuth_jitter_deg))
        elevation = np.deg2rad(rng.uniform(*cfg.elevation_range_deg))
        distance = rng.uniform(lo, hi)
        if rng.random() < cfg.roll_level_fraction:
            roll = np.deg2rad(rng.uniform(-cfg.roll_level_jitter_deg, cfg.roll_level_jitter_deg))
        else:
            roll = rng.uniform(-np.pi, np.pi)
        target = base + np.array([*rng.uniform(-cfg.target_jitter_m, cfg.target_jitter_m, 2),
                                  0.0])
        pose = orbit_camera(target, float(azimuth), float(elevation), float(distance),
                            float(roll))
        samples.append(CameraSample(pose, float(np.mod(azimuth, 2 * np.pi)), float(elevation),
                                    float(np.mod(roll + np.pi, 2 * np.pi) - np.pi),
                                    float(distance)))
    return samples


def orbit_camera(target_table: np.ndarray, azimuth_rad: float, elevation_rad: float,
                 distance_m: float, roll_rad: float) -> np.ndarray:
    """(4, 4) table_from_cam of an OpenCV camera on a sphere around target_table, looking at
    it, rotated by roll_rad about its optical axis (roll 0: image rows along the horizon;
    pi: upside down). Well defined at elevation pi/2 (straight down)."""
    direction = np.array([np.cos(elevation_rad) * np.cos(azimuth_rad),
                          np.cos(elevation_rad) * np.sin(azimuth_rad), np.sin(elevation_rad)])
    forward = -direction
    right = np.array([-np.sin(azimuth_rad), np.cos(azimuth_rad), 0.0])  # horizontal
    down = np.cross(forward, right)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    pose = np.eye(4)
    pose[:3, 0] = c * right + s * down
    pose[:3, 1] = -s * right + c * down
    pose[:3, 2] = forward
    pose[:3, 3] = np.asarray(target_table, float) + distance_m * direction
    return pose


def camera_roll_elevation(table_from_cam: np.ndarray) -> tuple[float, float]:
    """(roll, elevation) in radians of a camera pose, as orbit_camera defines them; roll is
    undefined looking straight down and then measured against the image x of azimuth 0."""
    forward, x_axis = table_from_cam[:3, 2], table_from_cam[:3, 0]
    elevation = float(np.arcsin(np.clip(-forward[2], -1.0, 1.0)))
    horizontal = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(horizontal) < 1e-6:
        horizontal = np.array([0.0, 1.0, 0.0])
    right = horizontal / np.linalg.norm(horizontal)
    down = np.cross(forward, right)
    return float(np.arctan2(x_axis @ down, x_axis @ right)), elevation
