"""Issue 6, nothing lost: a build killed in any stage leaves the previous output untouched.

The previous output is a real `--fast` build of the bundled example (once per module), copied
into each test. A second build with --overwrite is then killed in one stage:
- in-process (typer's runner): the stage function real2sim.pipeline calls raises RuntimeError
  (exit 1, "internal error") or KeyboardInterrupt (exit 130, "interrupted");
- out of process: the stage sends SIGTERM to its own process (exit 130 like Ctrl-C) or
  SIGKILL (no cleanup can run; the next build must remove the dead process's temp folder).
Afterwards every file of the previous output has its old bytes and nothing else is beside it.
The killed builds use a small ray-cast scene so that each stage is reached in well under a
second.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parent / "perception"))  # --import-mode=importlib

from perception_scenes import Box, Scene, render_scene  # noqa: E402
from real2sim.config import BuildConfig, fast_config  # noqa: E402
from real2sim_cli import data_commands  # noqa: E402,F401  registers synth/eval/train
from real2sim_cli.main import app  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "assets" / "examples" / "tabletop"
runner = CliRunner()

# stage -> (module, function) that real2sim.pipeline looks up when it reaches the stage
STAGES = {
    "perception": ("real2sim.perception.geometric", "perceive_geometric"),
    "geometry": ("real2sim.geometry.object", "build_objects_geometry"),
    "mjcf": ("real2sim.sim.write", "place_and_write_scene"),
    "validation": ("real2sim.sim.stability", "check_stability"),
    "render": ("real2sim.sim.render", "render_input_views"),
    "fidelity": ("real2sim.sim.fidelity", "fidelity_of_views"),
    "preview": ("real2sim.sim.render", "write_preview"),
    "scene.json": ("real2sim.pipeline", "_write_json"),
    "swap": ("real2sim.io.atomic", "_exchange_paths"),
}


def tree_digest(folder: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file below `folder`."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def leftovers(parent: Path) -> list[str]:
    """Hidden entries (temp folders, backups) in `parent`."""
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


def write_toml(path: Path, cfg: BuildConfig, cache: Path) -> Path:
    """The decomposition, mesh, validation and render sections of `cfg` as TOML."""
    lines = []
    for section in ("decomposition", "mesh", "validation", "render"):
        lines.append(f"[{section}]")
        for key, value in dataclasses.asdict(getattr(cfg, section)).items():
            if key == "cache_dir":
                value = str(cache)
            lines.append(f"{key} = {json.dumps(value)}")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory) -> Path:
    """$REAL2SIM_CACHE_DIR when set (a warm cache saves ~30 s of CoACD on the example), else
    one cache for the session, shared with the other modules."""
    env = os.environ.get("REAL2SIM_CACHE_DIR")
    return Path(env) if env else tmp_path_factory.getbasetemp() / "coacd-cache"


@pytest.fixture(scope="module")
def previous_output(tmp_path_factory, cache_dir) -> Path:
    """A complete `--fast` build of the bundled example, done once."""
    root = tmp_path_factory.mktemp("previous")
    cfg = dataclasses.replace(BuildConfig(), render=dataclasses.replace(
        BuildConfig().render, fidelity=False))
    config = write_toml(root / "fast.toml", cfg, cache_dir)
    result = runner.invoke(app, ["build", str(EXAMPLE / "color.png"), str(EXAMPLE / "depth.png"),
                                 "--out", str(root / "scene"), "--fast", "--quiet",
                                 "--config", str(config)])
    assert result.exit_code == 0, result.output
    assert (root / "scene" / "scene.json").is_file()
    return root / "scene"


@pytest.fixture(scope="module")
def small_capture(tmp_path_factory, cache_dir) -> Path:
    """A 200x150 one-box capture and kill.toml: the --fast settings with preview and fidelity
    on (so every stage runs; --fast itself would turn the preview off)."""
    folder = tmp_path_factory.mktemp("capture")
    frame, _, _ = render_scene(Scene(shapes=[Box((0.02, 0.03), (0.10, 0.06, 0.08), 25.0,
                                                 (0.2, 0.7, 0.3))]))
    Image.fromarray(frame.color).save(folder / "color.png")
    Image.fromarray(np.round(frame.depth_m * 1000).astype(np.uint16)).save(folder / "depth.png")
    k = frame.intrinsics
    (folder / "camera.json").write_text(json.dumps(
        {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width, "height": k.height}))
    fast = fast_config(BuildConfig())
    cfg = dataclasses.replace(fast, render=dataclasses.replace(fast.render, preview=True,
                                                               fidelity=True),
                              decomposition=dataclasses.replace(fast.decomposition, workers=1))
    write_toml(folder / "kill.toml", cfg, cache_dir)
    return folder


@pytest.fixture
def target(previous_output, tmp_path) -> Path:
    """A private copy of the previous output, alone in its folder."""
    copy = tmp_path / "parent" / "scene"
    shutil.copytree(previous_output, copy)
    return copy


def build_args(capture: Path, out: Path) -> list[str]:
    return ["build", str(capture / "color.png"), str(capture / "depth.png"), "--out", str(out),
            "--overwrite", "--quiet", "--config", str(capture / "kill.toml")]


def assert_untouched(target: Path, before: dict[str, str]) -> None:
    assert tree_digest(target) == before, "the previous output was changed"
    assert leftovers(target.parent) == [], "temporary files left behind"


# --- in-process: an exception in a stage ---------------------------------------------------

@pytest.mark.parametrize("stage", list(STAGES))
@pytest.mark.parametrize("error,code,words", [
    (RuntimeError, 1, "internal error"), (KeyboardInterrupt, 130, "interrupted")],
    ids=["crash", "ctrl-c"])
def test_fault_in_stage_keeps_previous_output(stage, error, code, words, small_capture, target,
                                              monkeypatch):
    import importlib
    module, name = STAGES[stage]
    calls = []

    def fail(*args, **kwargs):
        calls.append(name)
        raise error(f"injected fault in {stage}")

    monkeypatch.setattr(importlib.import_module(module), name, fail)
    before = tree_digest(target)
    result = runner.invoke(app, build_args(small_capture, target))
    assert calls, f"the build never reached {stage}: {result.output}"
    assert result.exit_code == code, result.output
    assert result.output.startswith("error:") and words in result.output, result.output
    assert "Traceback" not in result.output
    assert_untouched(target, before)


def test_unfaulted_build_does_replace_the_output(small_capture, target):
    """The control: without a fault the same command replaces the folder."""
    before = tree_digest(target)
    result = runner.invoke(app, build_args(small_capture, target))
    assert result.exit_code == 0, result.output
    after = tree_digest(target)
    assert after != before and "preview.png" in after
    assert leftovers(target.parent) == []


# --- out of process: signals -----------------------------------------------------------

# Replace one stage function by one that signals its own process, then run the CLI.
KILL_IN_STAGE = """
import importlib, os, signal, sys, time
module, name, signame = sys.argv[1:4]
def die(*args, **kwargs):
    os.kill(os.getpid(), getattr(signal, signame))
    time.sleep(60)  # never reached: SIGKILL ends us, the SIGTERM handler raises
    raise SystemExit(99)
setattr(importlib.import_module(module), name, die)
sys.argv = ["real2sim"] + sys.argv[4:]
from real2sim_cli.main import run
run()
"""


def run_killed(stage: str, signame: str, capture: Path, out: Path) -> subprocess.CompletedProcess:
    module, name = STAGES[stage]
    env = {**os.environ, "MUJOCO_GL": "osmesa", "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-c", KILL_IN_STAGE, module, name, signame,
                           *build_args(capture, out)],
                          env=env, capture_output=True, text=True, timeout=300, cwd=REPO)


@pytest.mark.parametrize("stage", ["geometry", "scene.json"])
def test_sigterm_in_stage_keeps_previous_output(stage, small_capture, target):
    before = tree_digest(target)
    result = run_killed(stage, "SIGTERM", small_capture, target)
    assert result.returncode == 130, result.stderr
    assert result.stderr.strip().startswith("error: interrupted"), result.stderr
    assert "Traceback" not in result.stderr
    assert_untouched(target, before)


def test_sigkill_keeps_previous_output_and_next_build_removes_the_temp(small_capture, target,
                                                                      monkeypatch):
    before = tree_digest(target)
    result = run_killed("validation", "SIGKILL", small_capture, target)
    assert result.returncode == -signal.SIGKILL, result.stderr
    assert tree_digest(target) == before, "the previous output was changed"
    stale = leftovers(target.parent)
    assert len(stale) == 1 and stale[0].startswith(".scene.tmp-"), stale  # no cleanup can run
    # The next build removes the dead process's temp when it starts (atomic_output_dir calls
    # clean_stale_temps), so even a next build that itself fails leaves a clean folder.
    import real2sim.sim.stability as stability

    def crash(*args, **kwargs):
        raise RuntimeError("injected fault in validation")

    monkeypatch.setattr(stability, "check_stability", crash)
    rerun = runner.invoke(app, build_args(small_capture, target))
    assert rerun.exit_code == 1, rerun.output
    assert_untouched(target, before)


def sigterm_during_swap(capture: Path, target: Path, monkeypatch):
    """Build over `target`, sending SIGTERM to ourselves once the folders are swapped."""
    import real2sim.io.atomic as atomic
    original = atomic._fsync_dir  # _commit calls it right after the swap
    sent = []

    def signal_then_sync(folder):
        if not sent:
            sent.append(folder)
            os.kill(os.getpid(), signal.SIGTERM)
        original(folder)

    monkeypatch.setattr(atomic, "_fsync_dir", signal_then_sync)
    result = runner.invoke(app, build_args(capture, target))
    assert sent, result.output
    return result


def test_sigterm_during_the_swap_leaves_a_complete_output(small_capture, target, monkeypatch):
    """The swap is shielded: a SIGTERM arriving then is handled after it, so the folder holds
    the complete new build, nothing is left beside it and the exit says interrupted."""
    before = tree_digest(target)
    result = sigterm_during_swap(small_capture, target, monkeypatch)
    assert result.exit_code == 130, result.output
    after = tree_digest(target)
    assert after != before and {"scene.xml", "scene.json", "preview.png"} <= set(after)
    assert leftovers(target.parent) == []


def test_sigterm_during_the_swap_does_not_claim_nothing_changed(small_capture, target,
                                                                monkeypatch):
    result = sigterm_during_swap(small_capture, target, monkeypatch)
    assert result.exit_code == 130, result.output
    assert "no output was changed" not in result.output, result.output


NO_GL_PROBE = """
import sys
from real2sim_cli.main import run
sys.argv = ["real2sim"] + sys.argv[1:]
try:
    run()
except SystemExit as exc:
    print("exit", exc.code, "OpenGL" in sys.modules)
"""


def test_a_build_makes_its_preview_without_importing_opengl(small_capture, tmp_path):
    # The preview and fidelity views are ray-cast (sim/raycast.py); a module that imports
    # mujoco before the build command would bring PyOpenGL back into every build.
    env = {**os.environ, "MUJOCO_GL": "osmesa"}
    result = subprocess.run([sys.executable, "-c", NO_GL_PROBE,
                             *build_args(small_capture, tmp_path / "scene")],
                            env=env, capture_output=True, text=True, timeout=300, cwd=REPO)
    assert result.stdout.split()[-3:] == ["exit", "0", "False"], result.stdout + result.stderr
    assert (tmp_path / "scene" / "preview.png").is_file()
    assert json.loads((tmp_path / "scene" / "scene.json").read_text())["fidelity"]["depth_mae_m"] \
        is not None
