"""The copyable examples of docs/robots.md run as written: our objects attached into a robot's
scene with MjSpec, and with dm_control.mjcf where dm_control is installed."""
from __future__ import annotations

import re
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "sim"))  # robot_arm, sim_scenes

from robot_arm import write_arm, write_scene_folder  # noqa: E402

DOC = Path(__file__).resolve().parents[1] / "docs" / "robots.md"
TABLE_TOP_M = 0.75  # the host's table top, where the examples put our table frame


def doc_example(name: str) -> str:
    """The python block after `<!-- tested: name -->` in docs/robots.md."""
    match = re.search(rf"<!-- tested: {name} -->\s*```python\n(.*?)```", DOC.read_text(), re.S)
    assert match, f"docs/robots.md has no example '{name}'"
    return match.group(1)


@pytest.fixture
def workdir(tmp_path, monkeypatch) -> Path:
    """scene/ (a scene folder of ours) and robot_scene.xml (a user's scene: the small arm on
    the floor beside a table whose top is at 0.75 m, MuJoCo's default options) in the cwd."""
    write_scene_folder(tmp_path / "scene")
    host = mujoco.MjSpec()
    host.modelname = "my_robot_scene"
    host.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1])
    host.worldbody.add_geom(name="my_table", type=mujoco.mjtGeom.mjGEOM_BOX,
                            size=[0.4, 0.4, TABLE_TOP_M / 2], pos=[0.5, 0, TABLE_TOP_M / 2])
    arm = mujoco.MjSpec.from_file(str(write_arm(tmp_path / "arm")))
    arm.option.timestep, arm.option.integrator = 0.002, mujoco.mjtIntegrator.mjINT_EULER
    host.attach(arm, prefix="arm_", frame=host.worldbody.add_frame(pos=[0.0, 0.0, TABLE_TOP_M]))
    (tmp_path / "robot_scene.xml").write_text(host.to_xml())
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_mjspec_example_puts_our_objects_on_the_hosts_table(workdir):
    namespace: dict = {}
    exec(compile(doc_example("mjspec_objects"), "docs/robots.md", "exec"), namespace)
    model, data = namespace["model"], namespace["data"]
    assert model.body("arm_base").id > 0 and model.actuator("arm_shoulder_act").id >= 0
    assert model.opt.impratio == 10.0 and model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    # object_00 rests at (-0.1, 0, 0.03) in our table frame: after 1 s it is still there,
    # moved onto the host's table top.
    np.testing.assert_allclose(data.body("scene/object_00").xpos, [0.4, 0.0, 0.78], atol=0.002)
    assert model.geom("scene/object_00_visual").id >= 0
    assert not (workdir / "MUJOCO_LOG.TXT").exists()  # options taken first: no attach conflict


def test_dm_control_example(workdir):
    pytest.importorskip("dm_control")
    namespace: dict = {}
    exec(compile(doc_example("dm_control_objects"), "docs/robots.md", "exec"), namespace)
    physics = namespace["physics"]
    for _ in range(499):
        physics.step()
    np.testing.assert_allclose(physics.named.data.xpos["object_00/object_00"],
                               [0.4, 0.0, 0.78], atol=0.002)
