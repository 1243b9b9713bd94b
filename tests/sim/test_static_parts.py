"""Static background parts in the MJCF (sim/spec.add_static_parts): fixed, named static_*."""
import mujoco
import numpy as np

from real2sim.config import SceneConfig
from real2sim.sim.spec import build_spec, compile_spec
from real2sim.types import StaticPart
from sim_scenes import example_scene


def wall_part() -> StaticPart:
    # a 1 cm thick, 8 cm tall wall along y at x = 0.2 (corners of one convex part)
    corners = np.array([[x, y, z] for x in (0.2, 0.21) for y in (-0.1, 0.1) for z in (0, 0.08)])
    return StaticPart(name="static_00", reason="container_wall", hulls_table=[corners])


def test_static_part_is_fixed_collision_geometry():
    table, objects, intrinsics, table_from_cam = example_scene()
    spec = build_spec(table, objects, intrinsics, table_from_cam, SceneConfig(),
                      statics=[wall_part()])
    model = compile_spec(spec)
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "static_00_collision_00")
    assert gid >= 0 and model.geom_bodyid[gid] == 0  # on the worldbody: no joint
    assert model.geom_contype[gid] == 1 and model.geom_group[gid] == 3
    vid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "static_00_visual_00")
    assert vid >= 0 and model.geom_contype[vid] == 0
    assert model.njnt == len(objects)  # one free joint per object, none for the wall
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.geom_xpos[gid][2], 0.04, atol=2e-3)
