"""`real2sim synth` picks its mesh folders from --meshes, else $REAL2SIM_MESHES."""
import json

import trimesh
from typer.testing import CliRunner

from real2sim.synth.config import MESHES_ENV, meshes_dirs_from_env
from real2sim_cli import data_commands  # noqa: F401  registers synth
from real2sim_cli.main import app

runner = CliRunner()
TINY_TOML = 'sensors = ["custom"]\nwidth = 96\nheight = 72\nlayout = "sparse"\nworkers = 1\n'


def _mesh_folder(path):
    path.mkdir()
    trimesh.creation.box((0.06, 0.05, 0.04)).export(path / "block.obj")
    return path


def _synth(tmp_path, out, *flags, env=None):
    config = tmp_path / "tiny.toml"
    config.write_text(TINY_TOML)
    args = ["synth", str(out), "--scenes", "1", "--views", "1", "--config", str(config),
            "--quiet", *map(str, flags)]
    result = runner.invoke(app, args, env=env)
    assert result.exit_code == 0, result.output
    return json.loads((out / "dataset.json").read_text())["config"]["meshes_dirs"]


def test_meshes_dirs_from_env_splits_on_pathsep():
    assert meshes_dirs_from_env({}) == ()
    assert meshes_dirs_from_env({MESHES_ENV: ""}) == ()
    assert meshes_dirs_from_env({MESHES_ENV: "/a:/b"}) == ("/a", "/b")


def test_env_folders_are_the_default_and_the_flag_wins(tmp_path):
    from_env, from_flag = _mesh_folder(tmp_path / "env"), _mesh_folder(tmp_path / "flag")
    env = {MESHES_ENV: str(from_env)}
    assert _synth(tmp_path, tmp_path / "a", env=env) == [str(from_env)]
    assert _synth(tmp_path, tmp_path / "b", "--meshes", from_flag, env=env) == [str(from_flag)]
    assert _synth(tmp_path, tmp_path / "c", env={MESHES_ENV: ""}) == []


def test_missing_env_folder_is_one_clear_line(tmp_path):
    config = tmp_path / "tiny.toml"
    config.write_text(TINY_TOML)
    result = runner.invoke(app, ["synth", str(tmp_path / "o"), "--scenes", "1", "--config",
                                 str(config), "--quiet"],
                           env={MESHES_ENV: str(tmp_path / "absent")})
    assert result.exit_code != 0
    assert "meshes folder does not exist" in result.output
    assert "Traceback" not in result.output
