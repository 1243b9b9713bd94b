"""Issue 6, property tests: random and corrupted images, depth and intrinsics thrown at
real2sim.io.frame.load_frame and real2sim.pipeline.build_scene.

The property: either the call succeeds with a well-formed result, or it raises a documented
Real2SimError subclass (one of real2sim.errors.ALL_ERRORS); never another exception, and after
an error no output folder and no temp folder exists. Images stay small (64x48 to 160x120) and
the build config is the cheapest that still runs every stage, so each example takes well under
a second.
"""
from __future__ import annotations

import dataclasses
import functools
import io
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parent / "perception"))  # --import-mode=importlib

from perception_scenes import Box, Scene, render_scene  # noqa: E402
from real2sim.config import BuildConfig, InputConfig, fast_config  # noqa: E402
from real2sim.errors import ALL_ERRORS, Real2SimError  # noqa: E402

FUZZ = settings(max_examples=25, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SIZES = st.sampled_from([(64, 48), (96, 72), (160, 120)])  # W, H
SPECIAL = [0.0, -1.0, np.nan, np.inf, -np.inf, 1e30, 65535.0]


def assert_documented(exc: Real2SimError) -> None:
    """A documented error: a listed subclass (so it has its exit code) with a message."""
    assert type(exc) in ALL_ERRORS, type(exc)
    message = str(exc)
    assert message.strip(), f"{type(exc).__name__} without a message"


# --- file writers driven by hypothesis ------------------------------------------------------

def png_bytes(array: np.ndarray, fmt: str = "PNG") -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(array).save(buffer, format=fmt)
    return buffer.getvalue()


def npy_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


@st.composite
def damaged(draw, data: bytes) -> bytes:
    """`data` unchanged, truncated, with flipped bytes, or replaced by random bytes."""
    how = draw(st.sampled_from(["keep", "keep", "keep", "truncate", "flip", "random"]))
    if how == "truncate":
        return data[:draw(st.integers(0, max(0, len(data) - 1)))]
    if how == "flip":
        body = bytearray(data)
        for pos in draw(st.lists(st.integers(0, len(body) - 1), min_size=1, max_size=8)):
            body[pos] ^= draw(st.integers(1, 255))
        return bytes(body)
    if how == "random":
        return draw(st.binary(min_size=0, max_size=256))
    return data


@st.composite
def color_files(draw, width: int, height: int) -> tuple[str, bytes]:
    """(suffix, bytes) of a colour image in some mode and format, maybe damaged."""
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    kind = draw(st.sampled_from(["rgb", "rgb", "jpeg", "gray", "rgba", "gray16"]))
    if kind == "gray16":
        data, suffix = png_bytes(rng.integers(0, 65535, (height, width)).astype(np.uint16)), ".png"
    elif kind == "gray":
        data, suffix = png_bytes(rng.integers(0, 255, (height, width), dtype=np.uint8)), ".png"
    elif kind == "rgba":
        data, suffix = png_bytes(rng.integers(0, 255, (height, width, 4), dtype=np.uint8)), ".png"
    else:
        image = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
        fmt, suffix = ("JPEG", ".jpg") if kind == "jpeg" else ("PNG", ".png")
        data = png_bytes(image, fmt)
    return suffix, draw(damaged(data))


@st.composite
def depth_arrays(draw, width: int, height: int) -> np.ndarray:
    """A depth array of some dtype and shape, metres-like or unit-like, with special values."""
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    dtype = draw(st.sampled_from([np.float32, np.float64, np.uint16, np.int32, np.uint8]))
    shape = draw(st.sampled_from([(height, width), (height, width), (height, width + 8),
                                  (height, width, 1), (height, width, 3), (0, width)]))
    scale = draw(st.sampled_from([1.0, 1000.0, 0.001, 1e6]))
    array = rng.uniform(0.3, 2.0, shape) * scale
    if draw(st.booleans()) and array.size:
        special = draw(st.sampled_from(SPECIAL))
        array[rng.random(shape) < draw(st.floats(0.0, 1.0))] = special
    with np.errstate(invalid="ignore", over="ignore"):
        if np.dtype(dtype).kind in "iu":
            info = np.iinfo(dtype)
            array = np.clip(np.nan_to_num(array, nan=0.0), info.min, info.max)
        return array.astype(dtype)


@st.composite
def depth_files(draw, width: int, height: int) -> tuple[str, bytes]:
    array = draw(depth_arrays(width, height))
    as_png = draw(st.booleans()) and array.dtype in (np.uint16, np.uint8) and array.ndim == 2 \
        and array.size > 0
    data = png_bytes(array) if as_png else npy_bytes(array)
    return (".png" if as_png else ".npy"), draw(damaged(data))


NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 5000),
                    st.text(max_size=4), st.none(), st.booleans())


@st.composite
def camera_texts(draw, width: int, height: int) -> str:
    """camera.json text: valid, with keys dropped or replaced by odd values, or not JSON."""
    good = {"fx": 0.9 * width, "fy": 0.9 * width, "cx": (width - 1) / 2, "cy": (height - 1) / 2,
            "width": width, "height": height}
    kind = draw(st.sampled_from(["good", "mutate", "mutate", "drop", "K", "garbage"]))
    if kind == "garbage":
        return draw(st.text(max_size=40))
    data: dict = dict(good)
    if kind == "mutate":
        for key in draw(st.lists(st.sampled_from(sorted(good)), min_size=1, max_size=3)):
            data[key] = draw(NUMBERS)
    elif kind == "drop":
        data.pop(draw(st.sampled_from(sorted(good))))
    elif kind == "K":
        k = [[good["fx"], 0, good["cx"]], [0, good["fy"], good["cy"]], [0, 0, 1]]
        k[draw(st.integers(0, 2))][draw(st.integers(0, 2))] = draw(NUMBERS)
        data = {"K": k}
    if draw(st.booleans()):
        data["depth_scale"] = draw(st.one_of(st.sampled_from([0.001, 1.0, 0.0, -1.0]), NUMBERS))
    return json.dumps(data, allow_nan=True)


# --- load_frame ----------------------------------------------------------------------------

def plane_depth_mm(width: int, height: int) -> np.ndarray:
    """(H, W) uint16 depth of a tilted plane, 600-800 mm: a valid depth image."""
    rows = np.linspace(600.0, 800.0, height)[:, None]
    return np.broadcast_to(rows, (height, width)).astype(np.uint16)


@settings(FUZZ, max_examples=40)  # ~50 ms each
@given(st.data())
def test_load_frame_raises_only_documented_errors(data):
    width, height = data.draw(SIZES)
    # Break one input (or all of them) so that every loader is reached, not only the first.
    broken = data.draw(st.sampled_from(["color", "depth", "camera", "scale", "all"]))
    with tempfile.TemporaryDirectory(prefix="r2s-fuzz-") as tmp:
        folder = Path(tmp)
        color_suffix, color = ".png", png_bytes(np.full((height, width, 3), 90, np.uint8))
        if broken in ("color", "all"):
            color_suffix, color = data.draw(color_files(width, height))
        depth_suffix, depth = ".png", png_bytes(plane_depth_mm(width, height))
        if broken in ("depth", "all"):
            depth_suffix, depth = data.draw(depth_files(width, height))
        (folder / f"color{color_suffix}").write_bytes(color)
        (folder / f"depth{depth_suffix}").write_bytes(depth)
        camera, camera_text = None, json.dumps(
            {"fx": 0.9 * width, "fy": 0.9 * width, "cx": (width - 1) / 2,
             "cy": (height - 1) / 2, "width": width, "height": height})
        if broken in ("camera", "all"):
            choice = data.draw(st.sampled_from(["beside", "file", "preset", "none"]))
            camera_text = data.draw(camera_texts(width, height)) if choice != "none" else None
            if choice == "file":
                camera = str(folder / "cam.json")
                (folder / "cam.json").write_text(camera_text)
                camera_text = None
            elif choice == "preset":
                camera = data.draw(st.sampled_from(["realsense_d435", "kinect_v1", "gopro"]))
        if camera_text is not None:
            (folder / "camera.json").write_text(camera_text)
        depth_scale = None
        if broken in ("scale", "all"):
            depth_scale = data.draw(st.sampled_from([0.001, 1.0, 0.0001, 0.0, -2.0, 5.0,
                                                     float("nan"), float("inf")]))
        from real2sim.io.frame import load_frame
        try:
            frame = load_frame(folder / f"color{color_suffix}", folder / f"depth{depth_suffix}",
                               camera, None, InputConfig(), depth_scale=depth_scale)
        except Real2SimError as exc:
            assert_documented(exc)
            return
        h, w = frame.depth_m.shape
        assert frame.color.shape == (h, w, 3) and frame.color.dtype == np.uint8
        assert frame.depth_m.dtype == np.float32 and np.isfinite(frame.depth_m).all()
        assert (frame.depth_m >= 0).all() and (frame.depth_m > 0).any()
        assert (frame.intrinsics.width, frame.intrinsics.height) == (w, h)


# --- build_scene ---------------------------------------------------------------------------

@functools.lru_cache(maxsize=1)
def base_capture() -> tuple[np.ndarray, np.ndarray, dict]:
    """(color (H, W, 3) uint8, depth (H, W) float32 m, camera dict) of a 160x120 one-box scene."""
    frame, _, _ = render_scene(Scene(
        shapes=[Box((0.02, 0.03), (0.10, 0.06, 0.08), 25.0, (0.2, 0.7, 0.3))],
        size=(160, 120), focal_px=144.0))
    k = frame.intrinsics
    camera = {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width,
              "height": k.height}
    return frame.color, frame.depth_m, camera


def cheap_config(cache: Path) -> BuildConfig:
    """--fast with one-hull CoACD, a short settle and no rendering: every stage, least work."""
    cfg = fast_config(BuildConfig())
    return dataclasses.replace(
        cfg,
        decomposition=dataclasses.replace(cfg.decomposition, threshold=1.0, resolution=100,
                                          mcts_iterations=5, mcts_nodes=5, workers=1,
                                          cache_dir=str(cache)),
        validation=dataclasses.replace(cfg.validation, seconds=0.2),
        render=dataclasses.replace(cfg.render, preview=False, fidelity=False))


@st.composite
def perturbed_depth(draw) -> np.ndarray:
    """The base scene's depth after one or two realistic-to-hostile changes."""
    _, depth, _ = base_capture()
    depth = depth.astype(np.float64)
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    for change in draw(st.lists(st.sampled_from(
            ["none", "noise", "holes", "special", "patch", "scale", "crop", "flip", "tilt"]),
            min_size=1, max_size=2)):
        if change == "noise":
            depth = depth + rng.normal(0.0, draw(st.floats(0.0, 0.05)), depth.shape)
        elif change == "holes":
            depth[rng.random(depth.shape) < draw(st.floats(0.0, 1.0))] = 0.0
        elif change == "special":
            depth[rng.random(depth.shape) < draw(st.floats(0.0, 1.0))] = draw(
                st.sampled_from(SPECIAL))
        elif change == "patch":
            r, c = rng.integers(0, depth.shape[0]), rng.integers(0, depth.shape[1])
            depth[r:r + 40, c:c + 60] = rng.uniform(0.0, 3.0, depth[r:r + 40, c:c + 60].shape)
        elif change == "scale":
            depth = depth * draw(st.sampled_from([1000.0, 0.001, -1.0, 2.5, 0.4]))
        elif change == "crop":
            depth = depth[:draw(st.integers(1, depth.shape[0])), :]
        elif change == "flip":
            depth = depth[::-1]
        elif change == "tilt":
            depth = depth * (1.0 + draw(st.floats(-0.5, 0.5)) * np.linspace(-1, 1, depth.shape[0]
                                                                            )[:, None])
    return depth.astype(np.float32)


@st.composite
def perturbed_camera(draw) -> dict:
    _, _, camera = base_capture()
    camera = dict(camera)
    for key in draw(st.lists(st.sampled_from(["fx", "fy", "cx", "cy"]), max_size=2)):
        camera[key] = camera[key] * draw(st.sampled_from([0.5, 0.8, 1.25, 2.0, -1.0, 0.0]))
    if draw(st.booleans()):
        camera["width"], camera["height"] = draw(st.sampled_from([(160, 120), (320, 240),
                                                                  (120, 160), (640, 360)]))
    return camera


@FUZZ
@given(depth=perturbed_depth(), camera=perturbed_camera(), as_png=st.booleans(),
       noisy_color=st.booleans())
def test_build_scene_raises_only_documented_errors_and_writes_nothing(depth, camera, as_png,
                                                                       noisy_color):
    from real2sim.pipeline import build_scene
    color, _, _ = base_capture()
    if noisy_color:
        rng = np.random.default_rng(int(depth.size))
        color = rng.integers(0, 255, color.shape, dtype=np.uint8)
    with tempfile.TemporaryDirectory(prefix="r2s-fuzz-") as tmp:
        folder = Path(tmp)
        Image.fromarray(color).save(folder / "color.png")
        if as_png:
            with np.errstate(invalid="ignore", over="ignore"):
                depth_mm = np.clip(np.nan_to_num(depth * 1000.0, nan=0.0), 0, 65535)
            depth_path = folder / "depth.png"
            Image.fromarray(np.round(depth_mm).astype(np.uint16)).save(depth_path)
        else:
            depth_path = folder / "depth.npy"
            np.save(depth_path, depth)
        (folder / "camera.json").write_text(json.dumps(camera))
        out = folder / "out" / "scene"
        try:
            result = build_scene(folder / "color.png", depth_path, out,
                                 cheap_config(folder / "cache"))
        except Real2SimError as exc:
            assert_documented(exc)
            assert not out.exists(), f"{type(exc).__name__} left an output folder"
            parent = out.parent
            assert not parent.exists() or not list(parent.iterdir()), "temp files left behind"
            return
        assert result.out_dir == out and (out / "scene.xml").is_file()
        scene = json.loads((out / "scene.json").read_text())
        assert len(scene["objects"]) == len(result.objects)
        assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]


def test_documented_errors_have_distinct_exit_codes():
    """The property tests accept exactly these; each has its own README exit code."""
    codes = [cls.exit_code for cls in ALL_ERRORS]
    assert len(set(codes)) == len(codes)
    assert all(issubclass(cls, Real2SimError) for cls in ALL_ERRORS)
    assert min(codes) >= 3 and 130 not in codes
