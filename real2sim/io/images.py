"""Reading colour and depth images into arrays with clear errors.

Colour: PNG or JPEG, 8 bits per channel, returned as (H, W, 3) uint8 RGB.
Depth: a 16-bit single-channel PNG in depth units (metres = value x depth_scale), a `.npy`
array (float in metres, or integers in depth units like a PNG) or an `.exr` float image in
metres. Returned as (H, W) float32 metres with 0 where there is no depth.
"""
from __future__ import annotations

import math
import struct
import warnings
import zlib
from pathlib import Path

import numpy as np
from PIL import Image

from real2sim.errors import ConfigError, DepthError, InputFileError

COLOR_FORMATS = ("PNG", "JPEG")
DEPTH_SUFFIXES = (".png", ".npy", ".exr")
# A tabletop photo has its median depth in this range; outside it the unit is wrong.
PLAUSIBLE_MEDIAN_M = (0.3, 3.0)
MEDIAN_TOO_FAR_M = 20.0
MEDIAN_TOO_NEAR_M = 0.05
# Depth units of common sensors, most common first: mm (RealSense D4xx, Kinect), m,
# 0.1 mm, 0.25 mm (RealSense L515), cm.
KNOWN_DEPTH_SCALES = (0.001, 1.0, 0.0001, 0.00025, 0.01, 0.1)
DEPTH_UNIT_NAMES = {0.001: "millimetres", 1.0: "metres", 0.0001: "units of 0.1 mm",
                    0.00025: "units of 0.25 mm (RealSense L515)", 0.01: "centimetres",
                    0.1: "units of 10 cm"}
# Errors PIL and zlib raise on corrupt, truncated or hostile files.
_DECODE_ERRORS = (OSError, SyntaxError, ValueError, EOFError, struct.error, zlib.error,
                  IndexError, TypeError, Image.DecompressionBombError)


def _require_file(path: Path, what: str) -> None:
    """InputFileError saying `what` (e.g. "depth file") is missing or a folder."""
    if not path.is_file():
        kind = "is a folder, not a file" if path.is_dir() else "does not exist"
        raise InputFileError(f"{path}: {what} {kind}; check the path")


def _open_image(path: Path, what: str) -> Image.Image:
    """Open and fully decode `path`, turning every decoder failure into one InputFileError."""
    _require_file(path, f"{what} image")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            image = Image.open(path)
            image.load()
    except Image.DecompressionBombError:
        raise InputFileError(
            f"{path}: {what} image is too large to decode safely; resize it below "
            f"{Image.MAX_IMAGE_PIXELS} pixels") from None
    except _DECODE_ERRORS as exc:
        raise InputFileError(
            f"{path}: cannot decode {what} image ({type(exc).__name__}: {exc}); the file is "
            "corrupt, truncated or not an image; re-export it as PNG") from None
    return image


def read_png_bit_depth(path: Path) -> int | None:
    """Bits per channel from a PNG's IHDR chunk, or None if `path` is not a PNG.

    PIL silently reduces 16-bit RGB PNGs to 8 bits, so the header is the only honest source.
    """
    with open(path, "rb") as f:
        head = f.read(26)
    if len(head) < 26 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    return head[24]


def load_color(path: str | Path) -> np.ndarray:
    """Read an 8-bit PNG or JPEG colour image.

    Returns (H, W, 3) uint8 RGB. RGBA loses its alpha, palette images are expanded and 8-bit
    grayscale is replicated to three channels. 16-bit images (colour or single-channel, which
    usually means a depth image was passed as colour) raise InputFileError.
    """
    path = Path(path)
    image = _open_image(path, "colour")
    if image.format not in COLOR_FORMATS:
        raise InputFileError(
            f"{path}: colour image is {image.format or 'an unknown format'}; it must be PNG or "
            "JPEG with 8 bits per channel")
    bits = read_png_bit_depth(path) if image.format == "PNG" else 8
    if image.mode in ("I", "I;16", "I;16B", "I;16L", "F") or (bits or 8) > 8:
        raise InputFileError(
            f"{path}: colour image has {bits or 'more than 8'} bits per channel (mode "
            f"{image.mode}); colour must be 8-bit RGB. Did you swap the colour and depth paths?")
    if image.mode in ("L", "LA", "1"):
        gray = np.asarray(image.convert("L"), dtype=np.uint8)
        return np.repeat(gray[:, :, None], 3, axis=2)
    if image.mode != "RGB":
        try:
            image = image.convert("RGB")
        except _DECODE_ERRORS as exc:
            raise InputFileError(
                f"{path}: cannot convert colour mode {image.mode} to RGB ({exc}); re-export "
                "it as 8-bit RGB PNG") from None
    color = np.asarray(image, dtype=np.uint8)
    if color.ndim != 3 or color.shape[2] != 3 or color.size == 0:
        raise InputFileError(f"{path}: colour image decoded to shape {color.shape}; expected "
                             "(H, W, 3) with H, W > 0")
    return np.ascontiguousarray(color)


def _read_depth_png(path: Path) -> np.ndarray:
    """(H, W) raw depth units from a 16-bit single-channel PNG."""
    image = _open_image(path, "depth")
    if image.format != "PNG":
        raise InputFileError(
            f"{path}: depth is {image.format or 'not a PNG'}; depth must be a 16-bit "
            "single-channel PNG in depth units or a float .npy in metres (JPEG is lossy and "
            "cannot hold depth)")
    bits = read_png_bit_depth(path)
    if image.mode not in ("I", "I;16", "I;16B", "I;16L"):
        channels = "single-channel" if image.mode in ("L", "1") else "RGB"
        raise InputFileError(
            f"{path} is {bits or 8}-bit {channels}; depth must be a 16-bit single-channel PNG "
            "in depth units or a float .npy in metres")
    raw = np.asarray(image)
    if raw.ndim != 2 or raw.size == 0:
        raise InputFileError(f"{path}: depth decoded to shape {raw.shape}; expected (H, W)")
    return raw


def _read_depth_npy(path: Path) -> np.ndarray:
    """(H, W) array from a .npy file: float metres or integer depth units."""
    _require_file(path, "depth file")
    try:
        array = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError, SyntaxError, TypeError, MemoryError) as exc:
        raise InputFileError(
            f"{path}: cannot read .npy depth ({type(exc).__name__}: {exc}); the file is "
            "corrupt, truncated or pickled; save it with numpy.save(path, depth_m)") from None
    if not isinstance(array, np.ndarray):
        array.close()
        raise InputFileError(f"{path}: is an .npz archive; depth must be a single (H, W) array "
                             "saved with numpy.save")
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    if array.ndim != 2 or array.size == 0:
        raise InputFileError(f"{path}: depth array has shape {array.shape}; expected (H, W)")
    if array.dtype.kind not in "fiu":
        raise InputFileError(f"{path}: depth array has dtype {array.dtype}; expected float "
                             "metres or integer depth units")
    return array


def _read_depth_exr(path: Path) -> np.ndarray:
    """(H, W) float metres from an OpenEXR file via imageio, when it has an EXR plugin."""
    _require_file(path, "depth file")
    try:
        import imageio.v3 as iio
        array = np.asarray(iio.imread(path))
    except ImportError:
        raise InputFileError(
            f"{path}: reading .exr needs imageio with an EXR plugin (or OpenCV), which is not "
            "installed; convert the depth to a float .npy in metres") from None
    except Exception as exc:  # imageio's plugins raise many unrelated types
        reason = (str(exc).splitlines() or [""])[0].rstrip(".")
        raise InputFileError(
            f"{path}: no installed reader could open this .exr ({reason}); "
            "install an EXR reader (imageio freeimage plugin or OpenCV) or convert the depth "
            "to a float .npy in metres") from None
    if array.ndim == 3:
        array = array[:, :, 0]  # EXR depth is often saved with the value in every channel
    if array.ndim != 2 or array.size == 0:
        raise InputFileError(f"{path}: EXR depth has shape {array.shape}; expected (H, W)")
    return array.astype(np.float32)


def _describe_empty(raw: np.ndarray) -> str:
    """Why no pixel of `raw` is a usable depth (all zero, NaN, inf, negative or a mix)."""
    n = raw.size
    nan = int(np.isnan(raw).sum()) if raw.dtype.kind == "f" else 0
    inf = int(np.isinf(raw).sum()) if raw.dtype.kind == "f" else 0
    finite = raw[np.isfinite(raw)] if raw.dtype.kind == "f" else raw
    zero, negative = int((finite == 0).sum()), int((finite < 0).sum())
    for count, name in ((zero, "zero"), (nan, "NaN"), (inf, "inf"), (negative, "negative")):
        if count == n:
            return f"all {n} pixels are {name}"
    return (f"no pixel is a positive finite depth in float32 range ({zero} zero, {negative} "
            f"negative, {nan} NaN, {inf} inf of {n})")


def suggest_depth_scale(median_raw: float) -> float:
    """The known depth unit that puts a raw median value at a tabletop distance.

    Prefers the first of KNOWN_DEPTH_SCALES giving a median in PLAUSIBLE_MEDIAN_M, else the
    one closest to 1 m on a log scale.
    """
    lo, hi = PLAUSIBLE_MEDIAN_M
    for scale in KNOWN_DEPTH_SCALES:
        if lo <= median_raw * scale <= hi:
            return scale
    return min(KNOWN_DEPTH_SCALES, key=lambda s: abs(math.log(median_raw * s)))


def check_depth_units(depth_m: np.ndarray, path: Path, scale: float, is_float: bool) -> None:
    """Raise DepthError when the median valid depth is no tabletop distance.

    depth_m: (H, W) metres, 0 invalid. `scale` is the depth_scale used (1.0 for float files).
    """
    median_m = float(np.median(depth_m[depth_m > 0]))
    if MEDIAN_TOO_NEAR_M <= median_m <= MEDIAN_TOO_FAR_M:
        return
    median_raw = median_m / scale
    better = suggest_depth_scale(median_raw)
    lo, hi = PLAUSIBLE_MEDIAN_M
    problem = (f"{path}: median valid depth is {median_m:.4g} m, implausible for a tabletop "
               f"(expected {lo}-{hi} m)")
    if is_float:  # float files are metres; the fix is to convert the file
        raise DepthError(
            f"{problem}; float depth must be in metres and these values look like units of "
            f"{better:g} m: multiply the array by {better:g} and save it again")
    unit = DEPTH_UNIT_NAMES.get(better, f"units of {better:g} m")
    read_as = "metres" if scale == 1.0 else f"units of {scale:g} m"
    raise DepthError(
        f"{problem}; this looks like {unit} read as {read_as}: pass --depth-scale {better:g} "
        f"(gives a median of {median_raw * better:.3g} m)")


def check_depth_scale(depth_scale: float) -> float:
    """Return `depth_scale` as float, or raise ConfigError unless it is finite and in (0, 1]."""
    try:
        scale = float(depth_scale)
    except (TypeError, ValueError):
        raise ConfigError(f"depth_scale {depth_scale!r} is not a number; pass e.g. "
                          "--depth-scale 0.001 for millimetres") from None
    if not (math.isfinite(scale) and 0.0 < scale <= 1.0):
        raise ConfigError(f"depth_scale {depth_scale!r} must be in (0, 1] metres per depth "
                          "unit; pass e.g. --depth-scale 0.001 for millimetres")
    return scale


def load_depth(path: str | Path, depth_scale: float) -> np.ndarray:
    """Read a depth image as (H, W) float32 metres, 0 = invalid.

    depth_scale: metres per unit of integer depth (16-bit PNG or integer .npy); float .npy and
    .exr files are metres already and ignore it. NaN, inf, zero and negative pixels become 0.
    Raises InputFileError for missing, corrupt or wrong-kind files and DepthError when no
    pixel holds depth or the median depth shows a wrong unit (the message names the likely
    --depth-scale).
    """
    path = Path(path)
    scale = check_depth_scale(depth_scale)
    suffix = path.suffix.lower()
    if suffix == ".png":
        raw = _read_depth_png(path)
    elif suffix == ".npy":
        raw = _read_depth_npy(path)
    elif suffix == ".exr":
        raw = _read_depth_exr(path)
    else:
        raise InputFileError(f"{path}: unsupported depth file type '{path.suffix}'; use one of "
                             f"{', '.join(DEPTH_SUFFIXES)}")
    is_float = raw.dtype.kind == "f"
    values = raw.astype(np.float64)
    used_scale = 1.0 if is_float else scale
    with np.errstate(over="ignore", invalid="ignore"):
        depth_m = np.where(np.isfinite(values) & (values > 0), values * used_scale, 0.0)
        depth_m = depth_m.astype(np.float32)  # beyond float32 range becomes inf, then invalid
    depth_m[~np.isfinite(depth_m)] = 0.0
    if not (depth_m > 0).any():
        raise DepthError(f"{path}: depth holds no data: {_describe_empty(raw)}; check that this "
                         "is the depth image of the capture")
    check_depth_units(depth_m, path, used_scale, is_float)
    return depth_m
