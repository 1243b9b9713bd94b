"""Camera intrinsics (file or preset) and extrinsics, checked for plausibility.

A camera file is JSON or YAML holding either `fx, fy, cx, cy` (optional `width`, `height`,
`depth_scale`) or a 3x3 matrix `K` (nested or flat 9; ROS camera_info `K:`/`k:` with
`width`/`height` or `image_width`/`image_height`; ROS calibration `camera_matrix: {data: [9]}`).

Resolution rule: intrinsics for another resolution with exactly the image's aspect ratio are
scaled to the image (the usual case of a calibration at 1280x720 used on 640x360) and a
warning is logged; a different aspect ratio means a crop and is an error. Missing intrinsics
are an error, never a guess.
"""
from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np

from real2sim.errors import CameraError
from real2sim.types import CameraIntrinsics

log = logging.getLogger(__name__)

FOV_RANGE_DEG = (20.0, 150.0)  # narrower is a telephoto, wider a fisheye: neither fits pinhole
MAX_FOCAL_RATIO = 1.5  # fx/fy beyond this means swapped or mistyped values, not real pixels
CAMERA_FILES_BESIDE_IMAGE = ("camera.json", "intrinsics.json")


def _nominal(fx: float, fy: float, width: int, height: int) -> CameraIntrinsics:
    """Intrinsics with the principal point at the image centre (pixel centres at integers)."""
    return CameraIntrinsics(fx, fy, (width - 1) / 2.0, (height - 1) / 2.0, width, height)


# Nominal colour-stream intrinsics, for when no calibration is at hand. Real units differ by
# a few per cent and their principal point is a few pixels off centre: prefer the camera's
# own calibration (e.g. `rs-enumerate-devices -c`, Azure Kinect's calibration API).
PRESETS: dict[str, CameraIntrinsics] = {
    # RealSense D415/D435 colour (OV2740) 640x480: factory calibrations cluster at
    # fx = fy = 613-618 px (the four RealSense captures in shared/data: 613-618).
    "realsense_d415": _nominal(615.0, 615.0, 640, 480),
    "realsense_d435": _nominal(615.0, 615.0, 640, 480),
    # RealSense L515 colour 1280x720: datasheet FOV 70 x 43 deg gives 914 px both ways.
    "realsense_l515": _nominal(914.0, 914.0, 1280, 720),
    # Azure Kinect colour 1280x720: datasheet FOV 90 x 59 deg gives 640/636 px; factory
    # calibrations are typically 605-613 px.
    "azure_kinect": _nominal(610.0, 610.0, 1280, 720),
    # Kinect v1 / PrimeSense colour 640x480: the ROS openni and TUM RGB-D default 525 px.
    "kinect_v1": _nominal(525.0, 525.0, 640, 480),
    # Kinect v2 colour 1920x1080: the libfreenect2 / iai_kinect2 default 1081.37 px.
    "kinect_v2": _nominal(1081.37, 1081.37, 1920, 1080),
}


def _known_presets() -> str:
    return ", ".join(sorted(PRESETS))


def _normalise_preset(name: str) -> str:
    return name.strip().lower().replace("-", "_").replace(" ", "_")


def find_camera_file(camera: str | Path | None, color_path: str | Path) -> Path | None:
    """The camera file `camera` names, or the one beside the colour image when `camera` is
    None; None for a preset name or when no file is found beside the image."""
    if camera is None:
        folder = Path(color_path).parent
        for name in CAMERA_FILES_BESIDE_IMAGE:
            if (folder / name).is_file():
                return folder / name
        return None
    path = Path(camera)
    if path.exists() or _normalise_preset(str(camera)) not in PRESETS:
        return path
    return None


def _read_structured(path: Path, what: str) -> object:
    """Parse a JSON or YAML file (by suffix; YAML for others, as YAML reads JSON too)."""
    if not path.is_file():
        kind = "is a folder, not a file" if path.is_dir() else "does not exist"
        raise CameraError(f"{path}: {what} file {kind}; check the path")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CameraError(f"{path}: cannot read {what} file ({exc}); it must be UTF-8 "
                          "JSON or YAML") from None
    is_json = path.suffix.lower() == ".json"
    if is_json:
        parse, errors = json.loads, (ValueError, RecursionError)
    else:
        import yaml  # here: 25 ms of start-up that a JSON camera file does not need
        parse, errors = yaml.safe_load, (ValueError, yaml.YAMLError, RecursionError)
    try:
        return parse(text)
    except errors as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CameraError(f"{path}: {what} file is not valid {'JSON' if is_json else 'YAML'} "
                          f"({first})") from None


def _read_mapping(path: Path, what: str = "camera") -> dict:
    """Parse a JSON or YAML file whose top level must be a mapping."""
    data = _read_structured(path, what)
    if not isinstance(data, dict):
        raise CameraError(f"{path}: {what} file must hold a mapping of keys, got "
                          f"{type(data).__name__}")
    return data


def _to_number(value: object, where: str) -> float:
    """A finite float from a JSON/YAML number (bools and strings rejected)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CameraError(f"{where} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise CameraError(f"{where} must be finite, got {value!r}")
    return number


def _to_size(value: object, where: str) -> int:
    number = _to_number(value, where)
    if number <= 0 or number != int(number) or number > 1_000_000:
        raise CameraError(f"{where} must be a positive whole number of pixels, got {value!r}")
    return int(number)


def _flatten_matrix(value: object, where: str, size: int) -> np.ndarray:
    """(size,) floats from a nested or flat list, or an OpenCV/ROS {"data": [...]} mapping."""
    if isinstance(value, dict):
        if "data" not in value:
            raise CameraError(f"{where} is a mapping without 'data'; give a nested or flat list")
        value = value["data"]
    if not isinstance(value, list):
        raise CameraError(f"{where} must be a list of numbers, got {type(value).__name__}")
    flat: list[object] = []
    for item in value:
        flat.extend(item if isinstance(item, list) else [item])
    if len(flat) != size:
        raise CameraError(f"{where} must have {size} numbers, got {len(flat)}")
    return np.array([_to_number(x, f"{where} entry") for x in flat])


def _intrinsics_from_mapping(data: dict, where: str) -> tuple[float, float, float, float]:
    """fx, fy, cx, cy from `fx..cy` keys or a 3x3 K (`K`, `k` or `camera_matrix`)."""
    keys = ("fx", "fy", "cx", "cy")
    present = [k for k in keys if k in data]
    if present:
        missing = [k for k in keys if k not in data]
        if missing:
            raise CameraError(f"{where}: missing key(s) {', '.join(missing)} (fx, fy, cx, cy "
                              "are all required)")
        return tuple(_to_number(data[k], f"{where}: '{k}'") for k in keys)  # type: ignore
    for key in ("K", "k", "camera_matrix"):
        if key in data:
            k = _flatten_matrix(data[key], f"{where}: '{key}'", 9).reshape(3, 3)
            scale = k[0, 0] if k[0, 0] != 0 else 1.0
            if abs(k[0, 1]) > 1e-3 * abs(scale) or np.any(np.abs(k[1:, 0]) > 1e-9) or (
                    abs(k[2, 1]) > 1e-9 or abs(k[2, 2] - 1.0) > 1e-6):
                raise CameraError(f"{where}: '{key}' is not a pinhole matrix [[fx, 0, cx], "
                                  f"[0, fy, cy], [0, 0, 1]] (got {k.tolist()})")
            return float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2])
    raise CameraError(f"{where}: no intrinsics found; expected keys fx, fy, cx, cy or a 3x3 "
                      f"'K' (found keys: {', '.join(sorted(map(str, data))) or 'none'})")


def _size_from_mapping(data: dict, where: str) -> tuple[int, int] | None:
    """(width, height) from `width`/`height` or `image_width`/`image_height`, if given."""
    for wkey, hkey in (("width", "height"), ("image_width", "image_height")):
        if wkey in data or hkey in data:
            if wkey not in data or hkey not in data:
                raise CameraError(f"{where}: give both '{wkey}' and '{hkey}' or neither")
            return _to_size(data[wkey], f"{where}: '{wkey}'"), _to_size(data[hkey],
                                                                        f"{where}: '{hkey}'")
    return None


def _fit_to_image(intr: CameraIntrinsics, width: int, height: int, where: str
                  ) -> CameraIntrinsics:
    """Scale `intr` to width x height when the aspect ratio matches exactly, else raise."""
    if (intr.width, intr.height) == (width, height):
        return intr
    if intr.width * height != intr.height * width:
        raise CameraError(
            f"{where}: intrinsics are for {intr.width}x{intr.height} but the image is "
            f"{width}x{height}, a different aspect ratio (a cropped image or another stream); "
            f"pass intrinsics calibrated at {width}x{height}")
    log.warning("%s: intrinsics for %dx%d scaled to the %dx%d image", where, intr.width,
                intr.height, width, height)
    return intr.scaled(width, height)


def check_intrinsics(intr: CameraIntrinsics, where: str) -> None:
    """Raise CameraError unless focal lengths, field of view and principal point are sane."""
    if intr.fx <= 0 or intr.fy <= 0:
        raise CameraError(f"{where}: focal lengths must be positive, got fx={intr.fx:g}, "
                          f"fy={intr.fy:g}")
    if max(intr.fx, intr.fy) > MAX_FOCAL_RATIO * min(intr.fx, intr.fy):
        raise CameraError(f"{where}: fx={intr.fx:g} and fy={intr.fy:g} differ by more than "
                          f"{MAX_FOCAL_RATIO}x; real cameras have near-square pixels, check them")
    lo, hi = FOV_RANGE_DEG
    for axis, focal, side in (("horizontal", intr.fx, intr.width), ("vertical", intr.fy,
                                                                    intr.height)):
        fov = math.degrees(2.0 * math.atan(side / (2.0 * focal)))
        if not lo <= fov <= hi:
            raise CameraError(
                f"{where}: {axis} field of view is {fov:.1f} deg (focal {focal:g} px over "
                f"{side} px); a tabletop RGB-D camera has {lo:g}-{hi:g} deg. Are the "
                "intrinsics for this resolution, in pixels?")
    if not (0.0 <= intr.cx <= intr.width and 0.0 <= intr.cy <= intr.height):
        raise CameraError(f"{where}: principal point ({intr.cx:g}, {intr.cy:g}) lies outside "
                          f"the {intr.width}x{intr.height} image; check cx and cy")


def load_intrinsics(camera: str | Path | None, color_path: str | Path, width: int,
                    height: int) -> CameraIntrinsics:
    """Intrinsics for a width x height image from a camera file, a preset or the folder.

    camera: a JSON/YAML file path, a preset name from PRESETS (case-insensitive), or None to
    use camera.json or intrinsics.json beside `color_path`. Raises CameraError when none is
    found, the file is malformed or the values are implausible.
    """
    if camera is None and find_camera_file(None, color_path) is None:
        raise CameraError(
            f"no intrinsics: pass --camera FILE or --camera PRESET (known presets: "
            f"{_known_presets()}); no {' or '.join(CAMERA_FILES_BESIDE_IMAGE)} beside "
            f"{color_path}")
    path = find_camera_file(camera, color_path)
    if path is None:
        name = _normalise_preset(str(camera))
        where = f"camera preset '{name}'"
        intr = _fit_to_image(PRESETS[name], width, height, where)
    else:
        if not path.exists() and path.suffix.lower() not in (".json", ".yaml", ".yml"):
            raise CameraError(
                f"--camera '{camera}' is neither a file nor a known preset; known presets: "
                f"{_known_presets()}")
        where = str(path)
        data = _read_mapping(path)
        fx, fy, cx, cy = _intrinsics_from_mapping(data, where)
        size = _size_from_mapping(data, where) or (width, height)
        intr = _fit_to_image(CameraIntrinsics(fx, fy, cx, cy, *size), width, height, where)
    check_intrinsics(intr, where)
    return intr


def read_depth_scale(camera_file: str | Path | None) -> float | None:
    """The camera file's `depth_scale` (metres per depth unit), or None if absent."""
    if camera_file is None:
        return None
    path = Path(camera_file)
    data = _read_mapping(path)
    if "depth_scale" not in data:
        return None
    scale = _to_number(data["depth_scale"], f"{path}: 'depth_scale'")
    if not 0.0 < scale <= 1.0:
        raise CameraError(f"{path}: 'depth_scale' {scale:g} must be in (0, 1] metres per "
                          "depth unit (0.001 for millimetres)")
    return scale


def load_extrinsics(path: str | Path) -> np.ndarray:
    """(4, 4) float64 scene_from_cam (the camera pose in the user's frame, which becomes the
    scene frame) from JSON/YAML (a 4x4 list or {"world_from_camera": ...}) or .npy.
    The rotation must be orthonormal with det +1 and the last row [0, 0, 0, 1]."""
    path = Path(path)
    where = f"{path}: extrinsics"
    if path.suffix.lower() == ".npy":
        if not path.is_file():
            raise CameraError(f"{path}: extrinsics file does not exist; check the path")
        try:
            matrix = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError, SyntaxError, TypeError) as exc:
            raise CameraError(f"{path}: cannot read .npy extrinsics ({exc}); save a (4, 4) "
                              "array with numpy.save") from None
        if not isinstance(matrix, np.ndarray) or matrix.shape != (4, 4) or (
                matrix.dtype.kind not in "fiu"):
            shape = getattr(matrix, "shape", "an .npz archive")
            if not isinstance(matrix, np.ndarray):
                matrix.close()
            raise CameraError(f"{path}: extrinsics must be a (4, 4) numeric array, got {shape}")
        matrix = matrix.astype(np.float64)
        if not np.all(np.isfinite(matrix)):
            raise CameraError(f"{path}: extrinsics contain NaN or inf")
    else:
        data = _read_structured(path, "extrinsics")
        if isinstance(data, dict):
            key = next((k for k in ("world_from_camera", "world_from_cam") if k in data), None)
            if key is None:
                raise CameraError(f"{path}: expected a 4x4 list or a mapping with "
                                  "'world_from_camera'")
            where, data = f"{path}: '{key}'", data[key]
        matrix = _flatten_matrix(data, where, 16).reshape(4, 4)
    check_rigid_transform(matrix, where)
    return matrix


def check_rigid_transform(matrix: np.ndarray, where: str, tol: float = 1e-3) -> None:
    """Raise CameraError unless (4, 4) `matrix` is a proper rigid transform."""
    if np.abs(matrix[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-6:
        raise CameraError(f"{where}: last row must be [0, 0, 0, 1], got {matrix[3].tolist()}")
    rotation = matrix[:3, :3]
    error = np.abs(rotation.T @ rotation - np.eye(3)).max()
    if error > tol:
        raise CameraError(f"{where}: rotation part is not orthonormal (|R^T R - I| = "
                          f"{error:.3g}); give a rigid transform without scale or shear")
    if np.linalg.det(rotation) < 0:
        raise CameraError(f"{where}: rotation has determinant -1 (a mirror); check the "
                          "handedness of the axes")
