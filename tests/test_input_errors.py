"""Issue 6, bad input: every error of the issue's list through `real2sim build`.

Each failing case asserts the README exit code, that the CLI prints exactly one line starting
with "error:" and no traceback, that the line names the file or value at fault, and that no
output folder (and no temp folder beside it) was created. The cases that must succeed (empty
table with --allow-empty, object cut by the border, large image, CoACD failure) check what
scene.json records. Cases already in tests/cli/test_main.py (missing colour file, unknown
backend, unknown preset, RGB 8-bit depth, all-zero PNG depth, bad config key, existing output)
are not repeated.

Inputs are tiny synthetic captures ray-cast with tests/perception/perception_scenes.py.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parent / "perception"))  # --import-mode=importlib

from perception_scenes import Box, Scene, render_scene  # noqa: E402
from real2sim_cli import data_commands  # noqa: E402,F401  registers synth/eval/train
from real2sim_cli.main import app  # noqa: E402

runner = CliRunner()
ONE_BOX = Scene(shapes=[Box((0.02, 0.03), (0.10, 0.06, 0.08), 25.0, (0.2, 0.7, 0.3))])


@pytest.fixture(scope="module")
def build_config(tmp_path_factory) -> Path:
    """A TOML that turns off what these tests do not look at (preview, fidelity, worker
    processes) and uses $REAL2SIM_CACHE_DIR or one CoACD cache shared by the test modules of
    the session."""
    cache = os.environ.get("REAL2SIM_CACHE_DIR") or tmp_path_factory.getbasetemp() / "coacd-cache"
    path = tmp_path_factory.mktemp("config") / "fast.toml"
    path.write_text("[render]\npreview = false\nfidelity = false\n"
                    f"[decomposition]\nworkers = 1\ncache_dir = \"{cache}\"\n")
    return path


def write_capture(folder: Path, scene: Scene = ONE_BOX, depth_mm: np.ndarray | None = None
                  ) -> Path:
    """color.png, depth.png (16-bit mm) and camera.json of a ray-cast `scene` in `folder`."""
    folder.mkdir(parents=True, exist_ok=True)
    frame, _, _ = render_scene(scene)
    Image.fromarray(frame.color).save(folder / "color.png")
    if depth_mm is None:
        depth_mm = np.round(frame.depth_m * 1000.0)
    Image.fromarray(np.asarray(depth_mm, np.uint16)).save(folder / "depth.png")
    k = frame.intrinsics
    (folder / "camera.json").write_text(json.dumps(
        {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width, "height": k.height}))
    return folder


def scene_depth_m(scene: Scene = ONE_BOX) -> np.ndarray:
    """(H, W) float32 metres of `scene`, 0 where no surface."""
    return render_scene(scene)[0].depth_m


def build(config: Path, color: Path, depth: Path, out: Path, *extra: str):
    args = ["build", color, depth, "--out", out, "--fast", "--quiet", "--config", config, *extra]
    return runner.invoke(app, [str(a) for a in args])


def assert_fails_cleanly(result, code: int, out: Path, *fragments: str,
                         one_line: bool = True) -> str:
    """Exit `code`, one 'error:' line holding every fragment, nothing written beside `out`."""
    text = result.output.strip()
    assert result.exit_code == code, text
    assert "Traceback" not in text
    assert text.startswith("error:"), text
    if one_line:
        assert len(text.splitlines()) == 1, text
    for fragment in fragments:
        assert fragment in text, f"{fragment!r} not in: {text}"
    assert not out.exists(), "an output folder was created"
    assert not list(out.parent.glob(f".{out.name}.*")), "temporary files left behind"
    return text


# --- files -------------------------------------------------------------------------------

def test_missing_depth_file(build_config, tmp_path):
    capture = write_capture(tmp_path / "in")
    result = build(build_config, capture / "color.png", capture / "nope.png", tmp_path / "o")
    assert_fails_cleanly(result, 3, tmp_path / "o", "nope.png", "does not exist")


@pytest.mark.parametrize("which", ["color", "depth"])
def test_unreadable_path_a_folder(build_config, tmp_path, which):
    # We run as root, so chmod 000 would not stop reading: a folder is the unreadable "file".
    capture = write_capture(tmp_path / "in")
    blocked = tmp_path / f"{which}_dir.png"
    blocked.mkdir()
    color = blocked if which == "color" else capture / "color.png"
    depth = blocked if which == "depth" else capture / "depth.png"
    result = build(build_config, color, depth, tmp_path / "o", "--camera",
                   str(capture / "camera.json"))
    assert_fails_cleanly(result, 3, tmp_path / "o", blocked.name, "folder")


def _corrupt(data: bytes) -> bytes:
    """Keep the magic number, scramble the rest, as a disk or transfer error would."""
    body = bytearray(data)
    for i in range(16, len(body), 7):
        body[i] ^= 0x5A
    return bytes(body)


def _truncate(data: bytes) -> bytes:
    return data[: len(data) // 2]


@pytest.mark.parametrize("kind,damage", [("png", _corrupt), ("png", _truncate),
                                         ("jpg", _corrupt), ("jpg", _truncate)])
def test_damaged_colour_image(build_config, tmp_path, kind, damage):
    capture = write_capture(tmp_path / "in")
    frame, _, _ = render_scene(ONE_BOX)
    path = tmp_path / f"color.{kind}"
    Image.fromarray(frame.color).save(path)
    path.write_bytes(damage(path.read_bytes()))
    result = build(build_config, path, capture / "depth.png", tmp_path / "o", "--camera",
                   str(capture / "camera.json"))
    assert_fails_cleanly(result, 3, tmp_path / "o", path.name)


@pytest.mark.parametrize("kind,damage", [("png", _corrupt), ("png", _truncate),
                                         ("npy", _corrupt), ("npy", _truncate)])
def test_damaged_depth_file(build_config, tmp_path, kind, damage):
    capture = write_capture(tmp_path / "in")
    path = capture / f"depth_bad.{kind}"
    depth_m = scene_depth_m()
    if kind == "png":
        Image.fromarray(np.round(depth_m * 1000).astype(np.uint16)).save(path)
    else:
        np.save(path, depth_m)
    path.write_bytes(damage(path.read_bytes()))
    result = build(build_config, capture / "color.png", path, tmp_path / "o")
    assert_fails_cleanly(result, 3, tmp_path / "o", path.name)


def test_colour_and_depth_sizes_differ(build_config, tmp_path):
    capture = write_capture(tmp_path / "in")
    depth_mm = np.round(scene_depth_m() * 1000).astype(np.uint16)
    Image.fromarray(depth_mm[:-10, :-10]).save(capture / "small_depth.png")
    result = build(build_config, capture / "color.png", capture / "small_depth.png", tmp_path / "o")
    assert_fails_cleanly(result, 3, tmp_path / "o", "color.png", "small_depth.png", "same size")


def test_eight_bit_single_channel_depth(build_config, tmp_path):
    capture = write_capture(tmp_path / "in")
    gray = np.clip(scene_depth_m() * 200, 0, 255).astype(np.uint8)
    Image.fromarray(gray, mode="L").save(capture / "depth8.png")
    result = build(build_config, capture / "color.png", capture / "depth8.png", tmp_path / "o")
    assert_fails_cleanly(result, 3, tmp_path / "o", "depth8.png", "8-bit", "16-bit")


# --- depth values ------------------------------------------------------------------------

@pytest.mark.parametrize("value,word", [(0.0, "zero"), (np.nan, "NaN"), (np.inf, "inf"),
                                        (-0.7, "negative")])
def test_depth_without_any_valid_pixel(build_config, tmp_path, value, word):
    capture = write_capture(tmp_path / "in")
    np.save(capture / "depth.npy", np.full((150, 200), value, np.float32))
    result = build(build_config, capture / "color.png", capture / "depth.npy", tmp_path / "o")
    assert_fails_cleanly(result, 4, tmp_path / "o", "depth.npy", f"are {word}")


def test_metres_stored_as_integers_names_depth_scale_1(build_config, tmp_path):
    capture = write_capture(tmp_path / "in")
    np.save(capture / "depth.npy", np.round(scene_depth_m()).astype(np.uint16))  # 0 or 1
    result = build(build_config, capture / "color.png", capture / "depth.npy", tmp_path / "o")
    assert_fails_cleanly(result, 4, tmp_path / "o", "depth.npy", "--depth-scale 1 ")


def test_millimetres_read_as_metres_names_depth_scale_0_001(build_config, tmp_path):
    capture = write_capture(tmp_path / "in")
    result = build(build_config, capture / "color.png", capture / "depth.png", tmp_path / "o",
                   "--depth-scale", "1")
    assert_fails_cleanly(result, 4, tmp_path / "o", "depth.png", "millimetres",
                         "--depth-scale 0.001")


# --- intrinsics --------------------------------------------------------------------------

def test_intrinsics_missing(build_config, tmp_path):
    capture = write_capture(tmp_path / "in")
    (capture / "camera.json").unlink()
    result = build(build_config, capture / "color.png", capture / "depth.png", tmp_path / "o")
    assert_fails_cleanly(result, 5, tmp_path / "o", "no intrinsics", "--camera",
                         "realsense_d435")


@pytest.mark.parametrize("text,fragment", [
    ('{"fx": 180, "fy": 180,', "not valid JSON"),
    ('{"fx": 180, "fy": 180, "cx": 99.5}', "cy"),
    ('{"fx": "wide", "fy": 180, "cx": 99.5, "cy": 74.5}', "'fx'"),
    ('[180, 180, 99.5, 74.5]', "mapping"),
])
def test_intrinsics_malformed(build_config, tmp_path, text, fragment):
    capture = write_capture(tmp_path / "in")
    (capture / "camera.json").write_text(text)
    result = build(build_config, capture / "color.png", capture / "depth.png", tmp_path / "o")
    assert_fails_cleanly(result, 5, tmp_path / "o", "camera.json", fragment)


@pytest.mark.parametrize("change,fragment", [
    ({"fx": 0.0}, "fx=0"),
    ({"fx": -180.0, "fy": -180.0}, "must be positive"),
    ({"cx": 450.0}, "principal point (450"),
    ({"width": 640, "height": 360}, "640x360"),
])
def test_intrinsics_implausible(build_config, tmp_path, change, fragment):
    capture = write_capture(tmp_path / "in")
    data = {**json.loads((capture / "camera.json").read_text()), **change}
    (capture / "camera.json").write_text(json.dumps(data))
    result = build(build_config, capture / "color.png", capture / "depth.png", tmp_path / "o")
    assert_fails_cleanly(result, 5, tmp_path / "o", "camera.json", fragment)


# --- perception --------------------------------------------------------------------------

def test_a_bare_ceiling_is_a_bare_table(build_config, tmp_path):
    """A plane seen from below (its normal points down in the image) looks exactly like a
    table seen by a camera rolled upside down: since issue 11 the support is found for any
    roll, so a bare one fails as an empty table (exit 7), not as a missing plane."""
    height, width, focal = 150, 200, 180.0
    rows = np.arange(height, dtype=np.float64)[:, None]
    # z = d / (1 - a y_n): nearer at the top of the image, like a ceiling above the camera
    # (a table is nearer at the bottom); the plane's normal points 50 deg down in the image.
    ray_y = (rows - (height - 1) / 2) / focal
    depth_m = np.broadcast_to(0.8 / (1.0 - 1.2 * ray_y), (height, width))
    capture = write_capture(tmp_path / "in", depth_mm=np.round(depth_m * 1000))
    result = build(build_config, capture / "color.png", capture / "depth.png", tmp_path / "o")
    assert_fails_cleanly(result, 7, tmp_path / "o", "no object found")


def test_no_table_plane_random_noise(build_config, tmp_path):
    # 160x120 uniform noise over 0.3-2.5 m: denoising keeps a few dozen of 19200 points, and
    # for most seeds 4 of them lie on a plane that then passes as a "table".
    for seed in range(4):
        rng = np.random.default_rng(seed)
        capture = tmp_path / f"in{seed}"
        capture.mkdir()
        Image.fromarray(np.full((120, 160, 3), 128, np.uint8)).save(capture / "color.png")
        Image.fromarray(rng.integers(300, 2500, (120, 160)).astype(np.uint16)).save(
            capture / "depth.png")
        (capture / "camera.json").write_text(json.dumps(
            {"fx": 144.0, "fy": 144.0, "cx": 79.5, "cy": 59.5, "width": 160, "height": 120}))
        out = tmp_path / f"o{seed}"
        result = build(build_config, capture / "color.png", capture / "depth.png", out)
        assert_fails_cleanly(result, 7, out, "no table plane")


def test_no_object_found_writes_nothing(build_config, tmp_path):
    capture = write_capture(tmp_path / "in", Scene())
    result = build(build_config, capture / "color.png", capture / "depth.png", tmp_path / "o")
    assert_fails_cleanly(result, 7, tmp_path / "o", "no object found", "--allow-empty")


def test_allow_empty_writes_a_table_only_scene_that_validates(build_config, tmp_path):
    capture = write_capture(tmp_path / "in", Scene())
    out = tmp_path / "o"
    result = build(build_config, capture / "color.png", capture / "depth.png", out,
                   "--allow-empty")
    assert result.exit_code == 0, result.output
    scene = json.loads((out / "scene.json").read_text())
    assert scene["objects"] == []
    assert scene["validation"]["passed"]
    check = runner.invoke(app, ["validate", str(out), "--json"])
    assert check.exit_code == 0, check.output
    assert json.loads(check.output)["passed"]


def test_object_cut_by_border_is_kept_and_flagged(build_config, tmp_path):
    # The right box reaches past the right image edge (x = 0.30 m at y = 0.05 m).
    scene = Scene(shapes=[Box((0.0, 0.03), (0.10, 0.06, 0.08), 0.0, (0.2, 0.7, 0.3)),
                          Box((0.30, 0.05), (0.12, 0.08, 0.08), 10.0, (0.8, 0.2, 0.2))])
    capture = write_capture(tmp_path / "in", scene)
    out = tmp_path / "o"
    result = build(build_config, capture / "color.png", capture / "depth.png", out)
    assert result.exit_code == 0, result.output
    objects = json.loads((out / "scene.json").read_text())["objects"]
    assert len(objects) == 2
    flagged = [o for o in objects if "cut_by_border" in o["flags"]]
    assert len(flagged) == 1 and flagged[0]["position"][0] > objects[0]["position"][0]


def test_small_object_is_kept_and_flagged(build_config, tmp_path):
    # With the default min_object_points (150 voxels of 4 mm) no object under 3 cm survives
    # segmentation, so "small" needs a lower threshold; the flag is the point here.
    scene = Scene(shapes=[Box((0.0, 0.0), (0.025, 0.025, 0.025), 15.0, (0.8, 0.2, 0.2))],
                  size=(400, 300), focal_px=360.0)
    capture = write_capture(tmp_path / "in", scene)
    config = tmp_path / "small.toml"
    config.write_text(build_config.read_text() + "[perception]\nmin_object_points = 20\n")
    out = tmp_path / "o"
    result = build(config, capture / "color.png", capture / "depth.png", out)
    assert result.exit_code == 0, result.output
    objects = json.loads((out / "scene.json").read_text())["objects"]
    assert [o["flags"].count("small") for o in objects] == [1]


def test_large_image_is_downsampled(build_config, tmp_path):
    # A 1280x960 render blown up 2x by pixel repetition is a genuine 2560x1920 capture whose
    # intrinsics are the render's scaled by 2, at a quarter of the ray-casting cost.
    frame, _, _ = render_scene(Scene(shapes=ONE_BOX.shapes, size=(1280, 960), focal_px=1152.0))
    capture = tmp_path / "in"
    capture.mkdir()
    color = frame.color.repeat(2, axis=0).repeat(2, axis=1)
    depth_mm = np.round(frame.depth_m * 1000).astype(np.uint16).repeat(2, axis=0).repeat(2, axis=1)
    Image.fromarray(color).save(capture / "color.png", compress_level=1)
    Image.fromarray(depth_mm).save(capture / "depth.png", compress_level=1)
    k = frame.intrinsics.scaled(2560, 1920)
    (capture / "camera.json").write_text(json.dumps(
        {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": 2560, "height": 1920}))
    out = tmp_path / "o"
    result = build(build_config, capture / "color.png", capture / "depth.png", out)
    assert result.exit_code == 0, result.output
    scene_json = json.loads((out / "scene.json").read_text())
    assert scene_json["input_downsample_factor"] == 2
    assert (scene_json["intrinsics"]["width"], scene_json["intrinsics"]["height"]) == (1280, 960)
    assert len(scene_json["objects"]) == 1


# --- geometry and simulation -------------------------------------------------------------

def test_coacd_failure_falls_back_to_the_hull_and_flags_it(build_config, tmp_path, monkeypatch):
    import real2sim.geometry.decompose as decompose

    def broken_coacd(vertices, faces, args, with_open3d=True):
        raise RuntimeError("CoACD assertion failed")  # what its C++ asserts surface as

    monkeypatch.setattr(decompose, "run_coacd", broken_coacd)
    config = tmp_path / "nocache.toml"  # a cache hit would never call CoACD; the box would
    # get a box primitive (no CoACD) with the default --collision auto, and one
    # hull (no CoACD) with the default decomposition.single_hull_fill
    config.write_text("[render]\npreview = false\nfidelity = false\n[collision]\n"
                      "mode = \"mesh\"\n[decomposition]\n"
                      "workers = 1\nsingle_hull_fill = 1.0\n"
                      f"cache_dir = \"{tmp_path / 'cache'}\"\n")
    capture = write_capture(tmp_path / "in")
    out = tmp_path / "o"
    result = build(config, capture / "color.png", capture / "depth.png", out)
    assert result.exit_code == 0, result.output
    objects = json.loads((out / "scene.json").read_text())["objects"]
    assert len(objects) == 1
    assert "hull_fallback" in objects[0]["flags"]
    assert objects[0]["convex_parts"] == 1


def _break_mujoco_compile(monkeypatch) -> None:
    """Make every scene reference a mesh that does not exist, as a bad spec would."""
    import mujoco
    import real2sim.sim.write as write
    original = write.build_spec

    def spec_with_a_bad_mesh_reference(*args, **kwargs):
        spec = original(*args, **kwargs)
        geom = spec.worldbody.add_geom()
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = "no_such_mesh"
        return spec

    monkeypatch.setattr(write, "build_spec", spec_with_a_bad_mesh_reference)


def test_scene_mujoco_will_not_compile_writes_nothing(build_config, tmp_path, monkeypatch):
    _break_mujoco_compile(monkeypatch)
    capture = write_capture(tmp_path / "in")
    result = build(build_config, capture / "color.png", capture / "depth.png", tmp_path / "o")
    assert_fails_cleanly(result, 9, tmp_path / "o", "no_such_mesh", one_line=False)


def test_scene_mujoco_will_not_compile_is_one_line(build_config, tmp_path, monkeypatch):
    _break_mujoco_compile(monkeypatch)
    capture = write_capture(tmp_path / "in")
    result = build(build_config, capture / "color.png", capture / "depth.png", tmp_path / "o")
    assert_fails_cleanly(result, 9, tmp_path / "o", "no_such_mesh", "Element name")
