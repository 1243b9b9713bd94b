"""Tests of real2sim.io.images: colour and depth reading and every error it reports."""
from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from PIL import Image

from real2sim.errors import ConfigError, DepthError, InputFileError, Real2SimError
from real2sim.io.images import (MEDIAN_TOO_FAR_M, MEDIAN_TOO_NEAR_M, load_color, load_depth,
                               suggest_depth_scale)

FUZZ = settings(max_examples=50, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def write_png_rgb16(path: Path, height: int = 4, width: int = 5) -> None:
    """A 16-bit-per-channel RGB PNG, which PIL cannot write itself."""
    raw = b"".join(b"\x00" + b"\x12\x34" * 3 * width for _ in range(height))

    def chunk(tag: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + tag + body + struct.pack(
            ">I", zlib.crc32(tag + body) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 16, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(
        raw)) + chunk(b"IEND", b""))


# ---- colour -------------------------------------------------------------------------------

def test_color_png_round_trip(tmp_path, samples):
    expected = samples.write_color(tmp_path / "c.png")
    color = load_color(tmp_path / "c.png")
    assert color.dtype == np.uint8 and color.shape == (48, 64, 3)
    np.testing.assert_array_equal(color, expected)


def test_color_jpeg_is_read_approximately(tmp_path, samples):
    expected = samples.write_color(tmp_path / "c.jpg")
    color = load_color(tmp_path / "c.jpg")
    assert color.shape == (48, 64, 3)
    assert np.abs(color.astype(int) - expected).mean() < 12  # lossy


def test_color_rgba_drops_alpha_and_gray_is_replicated(tmp_path):
    rgba = np.zeros((4, 6, 4), np.uint8)
    rgba[..., 0], rgba[..., 3] = 200, 7
    Image.fromarray(rgba).save(tmp_path / "a.png")
    assert load_color(tmp_path / "a.png").shape == (4, 6, 3)
    assert (load_color(tmp_path / "a.png")[..., 0] == 200).all()
    Image.fromarray(np.full((4, 6), 90, np.uint8)).save(tmp_path / "g.png")
    gray = load_color(tmp_path / "g.png")
    assert gray.shape == (4, 6, 3) and (gray == 90).all()


def test_color_16bit_gray_is_rejected_as_swapped_depth(tmp_path, samples):
    samples.write_depth_png(tmp_path / "d.png", samples.plane_depth_mm())
    with pytest.raises(InputFileError, match="8-bit RGB.*swap") as info:
        load_color(tmp_path / "d.png")
    assert info.value.exit_code == 3


def test_color_16bit_rgb_is_rejected(tmp_path):
    write_png_rgb16(tmp_path / "c16.png")
    with pytest.raises(InputFileError, match="16 bits per channel"):
        load_color(tmp_path / "c16.png")


@pytest.mark.parametrize("setup, pattern", [
    (lambda p: None, "does not exist"),
    (lambda p: p.mkdir(), "is a folder"),
    (lambda p: p.write_bytes(b"not an image at all"), "cannot decode"),
])
def test_color_missing_folder_or_garbage(tmp_path, setup, pattern):
    path = tmp_path / "color.png"
    setup(path)
    with pytest.raises(InputFileError, match=pattern) as info:
        load_color(path)
    assert str(path) in str(info.value)


def test_color_truncated_png(tmp_path, samples):
    samples.write_color(tmp_path / "c.png")
    data = (tmp_path / "c.png").read_bytes()
    (tmp_path / "t.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputFileError, match="corrupt, truncated"):
        load_color(tmp_path / "t.png")


def test_color_other_formats_are_rejected(tmp_path):
    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(tmp_path / "c.bmp")
    with pytest.raises(InputFileError, match="BMP.*PNG or JPEG"):
        load_color(tmp_path / "c.bmp")


# ---- depth --------------------------------------------------------------------------------

def test_depth_png_in_millimetres(tmp_path, samples):
    mm = samples.plane_depth_mm()
    mm[0, 0] = 0
    samples.write_depth_png(tmp_path / "d.png", mm)
    depth = load_depth(tmp_path / "d.png", 0.001)
    assert depth.dtype == np.float32 and depth.shape == mm.shape
    assert depth[0, 0] == 0.0
    np.testing.assert_allclose(depth[1:], mm[1:] * 0.001, rtol=1e-6)


def test_depth_float_npy_marks_nan_inf_negative_invalid(tmp_path):
    depth = np.full((8, 8), 0.7)
    depth[0, :4] = [np.nan, np.inf, -np.inf, -0.5]
    np.save(tmp_path / "d.npy", depth)
    out = load_depth(tmp_path / "d.npy", 0.5)  # float files are metres: scale ignored
    assert (out[0, :4] == 0).all() and np.allclose(out[1:], 0.7)


def test_depth_integer_npy_uses_scale_and_hw1_is_squeezed(tmp_path):
    np.save(tmp_path / "d.npy", np.full((6, 7, 1), 800, np.int32))
    out = load_depth(tmp_path / "d.npy", 0.001)
    assert out.shape == (6, 7) and np.allclose(out, 0.8)


def test_depth_8bit_rgb_png_names_the_fix(tmp_path, samples):
    samples.write_color(tmp_path / "depth.png")
    with pytest.raises(InputFileError, match="depth.png is 8-bit RGB; depth must be a 16-bit "
                       "single-channel PNG in depth units or a float .npy in metres"):
        load_depth(tmp_path / "depth.png", 0.001)


def test_depth_8bit_gray_png_is_rejected(tmp_path):
    Image.fromarray(np.full((4, 4), 9, np.uint8)).save(tmp_path / "depth.png")
    with pytest.raises(InputFileError, match="8-bit single-channel"):
        load_depth(tmp_path / "depth.png", 0.001)


def test_depth_jpeg_is_rejected(tmp_path, samples):
    samples.write_color(tmp_path / "depth.jpg")
    with pytest.raises(InputFileError, match="unsupported depth file type"):
        load_depth(tmp_path / "depth.jpg", 0.001)
    (tmp_path / "x.png").write_bytes(_jpeg_bytes(tmp_path))
    with pytest.raises(InputFileError, match="JPEG is lossy"):
        load_depth(tmp_path / "x.png", 0.001)


def _jpeg_bytes(tmp_path: Path) -> bytes:
    Image.fromarray(np.zeros((4, 4), np.uint8)).save(tmp_path / "j.jpg")
    return (tmp_path / "j.jpg").read_bytes()


@pytest.mark.parametrize("fill, pattern", [
    (0.0, "all 64 pixels are zero"), (np.nan, "all 64 pixels are NaN"),
    (np.inf, "all 64 pixels are inf"), (-1.0, "all 64 pixels are negative"),
])
def test_depth_without_data(tmp_path, fill, pattern):
    np.save(tmp_path / "d.npy", np.full((8, 8), fill))
    with pytest.raises(DepthError, match=pattern) as info:
        load_depth(tmp_path / "d.npy", 0.001)
    assert info.value.exit_code == 4


def test_depth_all_zero_png(tmp_path, samples):
    samples.write_depth_png(tmp_path / "d.png", np.zeros((5, 5)))
    with pytest.raises(DepthError, match="all 25 pixels are zero"):
        load_depth(tmp_path / "d.png", 0.001)


def test_depth_millimetres_read_as_metres_suggests_scale(tmp_path, samples):
    samples.write_depth_png(tmp_path / "d.png", samples.plane_depth_mm())
    with pytest.raises(DepthError, match=r"millimetres read as metres: pass --depth-scale 0.001"):
        load_depth(tmp_path / "d.png", 1.0)


def test_depth_metres_stored_as_integers_suggests_scale_one(tmp_path, samples):
    samples.write_depth_png(tmp_path / "d.png", np.full((5, 5), 1))
    with pytest.raises(DepthError, match=r"metres read as units of 0.001 m: pass --depth-scale 1 "
                       r"\(gives a median of 1 m\)"):
        load_depth(tmp_path / "d.png", 0.001)


def test_depth_float_millimetres_asks_for_conversion(tmp_path):
    np.save(tmp_path / "d.npy", np.full((5, 5), 750.0, np.float32))
    with pytest.raises(DepthError, match="must be in metres.*multiply the array by 0.001"):
        load_depth(tmp_path / "d.npy", 0.001)


@pytest.mark.parametrize("raw, scale", [(757, 0.001), (1, 1.0), (0.5, 1.0), (7570, 0.0001)])
def test_suggest_depth_scale_lands_on_a_tabletop(raw, scale):
    assert suggest_depth_scale(raw) == scale
    assert 0.3 <= raw * suggest_depth_scale(raw) <= 3.0


@pytest.mark.parametrize("array, pattern", [
    (np.zeros(5), r"shape \(5,\)"), (np.zeros((2, 2), bool), "dtype bool"),
    (np.zeros((0, 3)), r"shape \(0, 3\)"),
])
def test_depth_npy_wrong_shape_or_dtype(tmp_path, array, pattern):
    np.save(tmp_path / "d.npy", array)
    with pytest.raises(InputFileError, match=pattern):
        load_depth(tmp_path / "d.npy", 0.001)


def test_depth_npz_pickle_and_truncated_npy(tmp_path):
    np.savez(tmp_path / "d.npy", a=np.ones((3, 3)))
    (tmp_path / "d.npy.npz").rename(tmp_path / "z.npy")
    with pytest.raises(InputFileError, match="npz archive"):
        load_depth(tmp_path / "z.npy", 0.001)
    np.save(tmp_path / "p.npy", np.array([{"depth": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(InputFileError, match="pickled"):
        load_depth(tmp_path / "p.npy", 0.001)
    np.save(tmp_path / "t.npy", np.ones((20, 20)))
    (tmp_path / "t.npy").write_bytes((tmp_path / "t.npy").read_bytes()[:200])
    with pytest.raises(InputFileError, match="t.npy: cannot read .npy depth"):
        load_depth(tmp_path / "t.npy", 0.001)


def test_depth_exr_without_reader_or_corrupt(tmp_path):
    (tmp_path / "d.exr").write_bytes(b"v/1\x01 not really an exr")
    with pytest.raises(InputFileError, match=r"\.exr.*convert the depth to a float .npy"):
        load_depth(tmp_path / "d.exr", 0.001)


def test_depth_unknown_suffix_and_missing_file(tmp_path):
    with pytest.raises(InputFileError, match=r"'\.tif'.*\.png, \.npy, \.exr"):
        load_depth(tmp_path / "d.tif", 0.001)
    with pytest.raises(InputFileError, match="does not exist"):
        load_depth(tmp_path / "missing.png", 0.001)


@pytest.mark.parametrize("scale", [0.0, -1.0, float("nan"), 2.0, "mm"])
def test_depth_scale_out_of_range(tmp_path, samples, scale):
    samples.write_depth_png(tmp_path / "d.png", samples.plane_depth_mm())
    with pytest.raises(ConfigError, match="depth_scale"):
        load_depth(tmp_path / "d.png", scale)


def test_real_captures_load_in_metres(real_capture_dirs):
    for folder in real_capture_dirs:
        color = load_color(folder / "color.png")
        depth = load_depth(folder / "depth.png", 0.001)
        assert color.shape == (480, 640, 3) and depth.shape == (480, 640)
        assert 0.3 < float(np.median(depth[depth > 0])) < 1.5, folder.name


# ---- fuzzing: a Real2SimError subclass, or a result that keeps the functions' promises ------

def assert_valid_color(color) -> None:
    """What load_color promises when it returns: (H, W, 3) uint8 with H, W > 0."""
    assert isinstance(color, np.ndarray) and color.dtype == np.uint8
    assert color.ndim == 3 and color.shape[2] == 3 and color.shape[0] > 0 and color.shape[1] > 0


def assert_valid_depth(depth) -> None:
    """What load_depth promises when it returns: (H, W) float32 metres, finite, 0 = invalid,
    some valid pixels and a median valid depth at a plausible distance."""
    assert isinstance(depth, np.ndarray) and depth.dtype == np.float32 and depth.ndim == 2
    assert np.isfinite(depth).all() and (depth >= 0).all() and (depth > 0).any()
    assert MEDIAN_TOO_NEAR_M <= float(np.median(depth[depth > 0])) <= MEDIAN_TOO_FAR_M


def load_or_error(call):
    """call()'s result, or None when it raised a Real2SimError (anything else propagates)."""
    try:
        return call()
    except Real2SimError:
        return None


@FUZZ
@given(data=st.binary(max_size=300), suffix=st.sampled_from([".png", ".npy", ".exr"]))
def test_random_bytes_raise_only_real2sim_errors(tmp_path, data, suffix):
    path = tmp_path / f"f{suffix}"
    path.write_bytes(data)
    color = load_or_error(lambda: load_color(path))
    if color is not None:
        assert_valid_color(color)
    depth = load_or_error(lambda: load_depth(path, 0.001))
    if depth is not None:
        assert_valid_depth(depth)


@FUZZ
@given(cut=st.integers(min_value=0, max_value=2000), flip=st.integers(0, 2000))
def test_truncated_or_flipped_pngs_raise_only_real2sim_errors(tmp_path, samples, cut, flip):
    depth_mm = samples.plane_depth_mm(12, 16)
    samples.write_depth_png(tmp_path / "d.png", depth_mm)
    expected_color = samples.write_color(tmp_path / "c.png", 12, 16)
    for name in ("d.png", "c.png"):
        data = bytearray((tmp_path / name).read_bytes())
        intact = flip >= len(data) and cut >= len(data)
        if flip < len(data):
            data[flip] ^= 0x5A
        (tmp_path / "bad.png").write_bytes(bytes(data[: max(cut, 1)]))
        color = load_or_error(lambda: load_color(tmp_path / "bad.png"))
        depth = load_or_error(lambda: load_depth(tmp_path / "bad.png", 0.001))
        if color is not None:
            assert_valid_color(color)
        if depth is not None:
            assert_valid_depth(depth)
        if intact and name == "c.png":  # the untouched file reads back exactly
            np.testing.assert_array_equal(color, expected_color)
        if intact and name == "d.png":
            np.testing.assert_allclose(depth, depth_mm * 0.001, rtol=1e-6)


@FUZZ
@given(array=hnp.arrays(
    dtype=st.sampled_from([np.float32, np.float64, np.uint16, np.int32, np.int8, np.float16]),
    shape=hnp.array_shapes(min_dims=1, max_dims=3, min_side=0, max_side=6)))
def test_random_arrays_give_valid_depth_or_real2sim_error(tmp_path, array):
    np.save(tmp_path / "d.npy", array)
    try:
        depth = load_depth(tmp_path / "d.npy", 0.001)
    except Real2SimError:
        return
    assert depth.dtype == np.float32 and depth.ndim == 2
    assert np.isfinite(depth).all() and (depth >= 0).all() and (depth > 0).any()
