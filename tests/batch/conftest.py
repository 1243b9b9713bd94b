"""Small captures for the batch tests: copies of the bundled example (640x480, built at
320x240 with --fast, about 2 s each) and a corrupt one."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "assets" / "examples" / "tabletop"


def _copy_capture(folder: Path, corrupt: bool = False, camera_name: str = "camera.json") -> Path:
    folder.mkdir(parents=True)
    for name in ("color.png", "depth.png"):
        shutil.copyfile(EXAMPLE / name, folder / name)
    shutil.copyfile(EXAMPLE / "camera.json", folder / camera_name)
    if corrupt:  # a depth image that is not a PNG: `real2sim build` exits 3 on it
        (folder / "depth.png").write_bytes(b"this is not a PNG file")
    return folder


@pytest.fixture(scope="session")
def make_capture():
    """make_capture(folder, corrupt=False, camera_name="camera.json"): a copy of the example
    capture in `folder`."""
    return _copy_capture


@pytest.fixture(scope="session")
def small_config(tmp_path_factory) -> Path:
    """A --config file for the quickest build there is (with --fast): 2x down-sampled input."""
    path = tmp_path_factory.mktemp("config") / "small.toml"
    path.write_text("[input]\nmax_image_side_px = 320\n")
    return path


@pytest.fixture(scope="session")
def small_cfg():
    """The BuildConfig of `--fast --config small.toml`, for library-level calls."""
    from real2sim.config import BuildConfig, fast_config, merge_config
    return merge_config(fast_config(BuildConfig()), {"input": {"max_image_side_px": 320}})


def _scene_bytes(scene_dir: Path, timings: bool = True) -> dict[str, bytes]:
    return {str(p.relative_to(scene_dir)): p.read_bytes() for p in sorted(scene_dir.rglob("*"))
            if p.is_file() and (timings or p.name != "timings.json")}


@pytest.fixture(scope="session")
def scene_bytes():
    """scene_bytes(folder, timings=True): relative path -> bytes of every file of a scene
    folder (timings=False leaves out timings.json, which holds wall times)."""
    return _scene_bytes
