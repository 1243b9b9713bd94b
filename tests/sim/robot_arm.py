"""A small arm written by the tests (no downloads) and a scene folder to attach it to.

The arm: a cylinder base (radius 5 cm, 6 cm tall) on its own frame's z = 0, a 10 cm vertical
link turning about z (`yaw`), so the shoulder is 16 cm high, a 20 cm link turning about y
(`shoulder`) and a 4 cm gripper box on a third hinge (`elbow`); position actuators on the three
joints; keyframe `home` holds the second link raised and the gripper pointing down, about 24 cm
above the table, and `reach` stretches it forward level with the shoulder. Its file sets timestep 0.001 and RK4, which the scene
replaces.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from real2sim.config import SceneConfig
from real2sim.sim.write import place_and_write_scene
from sim_scenes import example_scene

ARM_XML = """<mujoco model="tiny_arm">
  <compiler angle="radian"/>
  <option timestep="0.001" integrator="RK4"/>
  <default>
    <joint damping="1" armature="0.01"/>
    <position kp="50" kv="5"/>
  </default>
  <worldbody>
    <body name="base">
      <geom name="base_geom" type="cylinder" size="0.05 0.03" pos="0 0 0.03"/>
      <body name="link1" pos="0 0 0.06">
        <joint name="yaw" axis="0 0 1" range="-3 3"/>
        <geom name="link1_geom" type="capsule" fromto="0 0 0 0 0 0.1" size="0.02"/>
        <body name="link2" pos="0 0 0.1">
          <joint name="shoulder" axis="0 1 0" range="-2 2"/>
          <geom name="link2_geom" type="capsule" fromto="0 0 0 0.2 0 0" size="0.02"/>
          <body name="gripper" pos="0.2 0 0">
            <joint name="elbow" axis="0 1 0" range="-2.5 2.5"/>
            <geom name="gripper_geom" type="box" size="0.02 0.02 0.02" pos="0.03 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>ACTUATORS</actuator>
  <keyframe>
    <key name="home" qpos="0 -0.5 1.0" KEYCTRL/>
    <key name="reach" qpos="0 0 0" KEYCTRL/>
  </keyframe>
</mujoco>
"""
ACTUATORS = """
    <position name="yaw_act" joint="yaw" ctrlrange="-3 3"/>
    <position name="shoulder_act" joint="shoulder" ctrlrange="-2 2"/>
    <position name="elbow_act" joint="elbow" ctrlrange="-2.5 2.5"/>
  """


def write_arm(folder: Path, actuated: bool = True) -> Path:
    """folder/arm.xml; actuated=False: no actuators (a limp arm that falls unless held)."""
    folder.mkdir(parents=True, exist_ok=True)
    text = ARM_XML.replace("ACTUATORS", ACTUATORS if actuated else "")
    text = text.replace(" KEYCTRL", ' ctrl="0 -0.5 1.0"' if actuated else "", 1)
    text = text.replace(" KEYCTRL", ' ctrl="0 0 0"' if actuated else "", 1)
    path = folder / "arm.xml"
    path.write_text(text)
    return path


def write_scene_folder(folder: Path, extra_objects: tuple = ()) -> Path:
    """The sim tests' example scene (sim_scenes.example_scene: three objects around the origin
    of a 0.6 m table, camera 0.6 m above the origin) plus the scene.json fields `attach`
    reads (extra_objects: more SceneObjects, not listed there); returns scene.xml."""
    table, objects, intrinsics, cam_pose = example_scene()
    xml, _ = place_and_write_scene(table, objects + list(extra_objects), intrinsics, cam_pose,
                                   SceneConfig(), folder)
    objects = [{"name": name, "position": position, "stability": {}}
               for name, position in (("object_00", [-0.1, 0.0, 0.03]),
                                      ("object_01", [0.1, 0.0, 0.02]),
                                      ("object_02", [0.0, 0.1, 0.05]))]
    scene = {"format": "real2sim-scene", "version": 1, "world_from_camera": cam_pose.tolist(),
             "table": {"extent_table_frame": [-0.3, 0.3, -0.3, 0.3],
                       "scene_from_table": np.eye(4).tolist()},
             "objects": objects,
             "validation": {"passed": True, "repaired": False}}
    (folder / "scene.json").write_text(json.dumps(scene))
    return xml
