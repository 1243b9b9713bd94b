"""`real2sim attach`, `build --robot` and `validate --options`, through typer's test runner."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))  # robot_arm, sim_scenes

from real2sim_cli.main import app  # noqa: E402
from real2sim_cli import robot_commands  # noqa: E402,F401  registers attach
from robot_arm import write_arm, write_scene_folder  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[2] / "assets" / "examples" / "tabletop"
runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def one_line_error(result, code: int) -> str:
    assert result.exit_code == code, result.output
    text = result.output.strip()
    assert text.startswith("error:") and "Traceback" not in text and "\n" not in text, text
    return text


@pytest.fixture
def scene_dir(tmp_path) -> Path:
    return write_scene_folder(tmp_path / "scene").parent


def test_attach_at_the_default_pose(scene_dir, tmp_path):
    result = invoke("attach", scene_dir, write_arm(tmp_path / "robot"))
    assert result.exit_code == 0, result.output
    assert "robot arm.xml (robot/...) at x -0.300" in result.output
    assert "robot touches nothing at its keyframe" in result.output
    assert "timestep 0.001 -> 0.002" in result.output
    scene = json.loads((tmp_path / "scene_robot" / "scene.json").read_text())
    assert scene["robot"]["keyframe"] == "home" and scene["validation"]["passed"]
    assert (tmp_path / "scene_robot" / "scene.xml").is_file()
    again = invoke("attach", scene_dir, write_arm(tmp_path / "robot"))
    assert "exists; pass --overwrite" in one_line_error(again, 10)


def test_attach_into_an_object_reports_the_collision_and_exits_11(scene_dir, tmp_path):
    result = invoke("attach", scene_dir, write_arm(tmp_path / "robot"), "--robot-pose",
                    "-0.1,0,0,0", "--out", tmp_path / "clash")
    assert result.exit_code == 11, result.output
    assert "robot collision: robot/base_geom touches object_00" in result.output
    assert "error:" in result.output and "--robot-pose" in result.output
    collisions = json.loads((tmp_path / "clash" / "scene.json").read_text())["robot"]["collisions"]
    assert {c["object"] for c in collisions} == {"object_00"}


def test_bad_robot_file_is_one_line_and_exit_3(scene_dir, tmp_path):
    text = one_line_error(invoke("attach", scene_dir, tmp_path / "nope.xml"), 3)
    assert "nope.xml does not exist" in text
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><geom type='mesh' mesh='missing'/></worldbody></mujoco>")
    text = one_line_error(invoke("attach", scene_dir, broken), 3)
    assert "broken.xml: MuJoCo could not compile it" in text
    assert not (tmp_path / "scene_robot").exists()


def test_bad_robot_flags_are_config_errors(scene_dir, tmp_path):
    arm = write_arm(tmp_path / "robot")
    assert "x,y,z,yaw" in one_line_error(invoke("attach", scene_dir, arm, "--robot-pose", "1,2"), 6)
    text = one_line_error(invoke("attach", scene_dir, arm, "--robot-keyframe", "wave"), 6)
    assert "home, reach" in text


def test_build_with_a_bad_robot_fails_before_any_work(tmp_path):
    result = invoke("build", EXAMPLE / "color.png", EXAMPLE / "depth.png", "--out",
                    tmp_path / "out", "--robot", tmp_path / "nope.xml")
    assert "nope.xml does not exist" in one_line_error(result, 3)
    assert not (tmp_path / "out").exists()
    result = invoke("build", EXAMPLE / "color.png", EXAMPLE / "depth.png", "--out",
                    tmp_path / "out", "--robot-keyframe", "home")
    assert "need --robot" in one_line_error(result, 6)


def test_validate_with_default_options(scene_dir, tmp_path):
    result = invoke("validate", scene_dir, "--options", "default")
    assert result.exit_code == 0 and "passed" in result.output, result.output
    floating = tmp_path / "floating.xml"  # stands only with gravity off
    floating.write_text('<mujoco><option><flag gravity="disable"/></option><worldbody>'
                        '<body name="box" pos="0 0 1"><freejoint/><geom type="box" '
                        'size="0.02 0.02 0.02"/></body></worldbody></mujoco>')
    assert invoke("validate", floating).exit_code == 0
    assert invoke("validate", floating, "--options", "default").exit_code == 11
    assert "scene, default" in one_line_error(invoke("validate", floating, "--options", "x"), 6)


def test_validate_holds_the_robot_recorded_in_scene_json(scene_dir, tmp_path):
    assert invoke("attach", scene_dir, write_arm(tmp_path / "robot", actuated=False),
                  "--robot-keyframe", "home").exit_code == 0
    result = invoke("validate", tmp_path / "scene_robot", "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert sorted(report["translation_m"]) == ["object_00", "object_01", "object_02"]


def test_build_with_a_robot_end_to_end(tmp_path, monkeypatch):
    monkeypatch.setenv("REAL2SIM_CACHE_DIR", str(tmp_path / "cache"))
    result = invoke("build", EXAMPLE / "color.png", EXAMPLE / "depth.png", "--out",
                    tmp_path / "out", "--fast", "--robot", write_arm(tmp_path / "robot"))
    assert result.exit_code == 0, result.output
    scene = json.loads((tmp_path / "out" / "scene.json").read_text())
    robot = scene["robot"]
    assert robot["pose_source"] == "default" and robot["keyframe"] == "home"
    assert "default_options" in scene["validation"]
    assert "robot arm.xml" in result.output
    assert (tmp_path / "out" / "meshes").is_dir()
