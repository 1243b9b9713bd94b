"""A hollow container's collision parts are wedges of its shell (geometry/shell.py): they cover
the wall and the floor and leave the inside free, where a robot puts things."""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from real2sim.config import CollisionConfig, DecompositionConfig, MeshConfig
from real2sim.eval.metrics import inside_mesh, volumetric_iou
from real2sim.geometry.object import SHELL_PARTS, build_objects_geometry, build_visual_mesh
from real2sim.geometry.shell import SECTORS, shell_parts
from real2sim.types import OccupancyGrid

VOXEL = 0.004
R_OUT, R_IN, HEIGHT, FLOOR = 0.04, 0.032, 0.08, 0.01  # a cup, metres (2-voxel wall and floor)
AXIS = (np.array([0.0, 0.0, HEIGHT / 2]), np.array([0.0, 0.0, 1.0]))  # rim centre, up


@pytest.fixture(scope="module")
def cup():
    """(visual mesh, grid) of an open cup about the box frame's z axis, z = 0 at mid-height."""
    shape = (25, 25, 25)
    origin = -(np.array(shape, float) - 1) / 2 * VOXEL
    grid = OccupancyGrid(np.zeros(shape, np.float32), origin, VOXEL)
    c = grid.centers_box()
    rho = np.hypot(c[:, 0], c[:, 1])
    z = c[:, 2] + HEIGHT / 2  # height above the cup's bottom
    solid = (rho < R_OUT) & (z > 0) & (z < HEIGHT) & ((rho > R_IN) | (z < FLOOR))
    grid.occupancy[...] = solid.reshape(shape)
    visual, _ = build_visual_mesh(grid, MeshConfig(), "cup")
    return visual, grid


def ring(radius: float, height: float, count: int = 24) -> np.ndarray:
    """(count, 3) points round the axis at this radius and height above the cup's bottom."""
    a = np.linspace(0, 2 * np.pi, count, endpoint=False)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a),
                            np.full(count, height - HEIGHT / 2)])


def parts_of(cup, max_parts: int = 48):
    visual, grid = cup
    return shell_parts(visual, grid, *AXIS, max_parts=max_parts, max_vertices=64)


def test_the_parts_cover_the_wall_and_floor_and_leave_the_inside_free(cup):
    parts = parts_of(cup)
    assert SECTORS <= len(parts) <= 48
    assert all(len(p.vertices) <= 64 and p.convex_hull.is_volume for p in parts)
    wall = np.vstack([ring((R_IN + R_OUT) / 2, h) for h in (0.02, 0.04, 0.06)])
    assert inside_mesh(wall, parts, convex_parts=True).all()
    floor = np.vstack([ring(r, 0.006) for r in (0.005, 0.015, 0.025)])
    assert inside_mesh(floor, parts, convex_parts=True).all()
    # the inside, also where a wedge's hull would span from the rim to the floor's centre
    inside = np.vstack([ring(0.6 * R_IN, 0.6 * HEIGHT), ring(0.8 * R_IN, 0.3 * HEIGHT),
                        ring(0.0, 0.5 * HEIGHT, 1), ring(0.5 * R_IN, FLOOR + 0.01)])
    assert not inside_mesh(inside, parts, convex_parts=True).any()
    assert volumetric_iou(parts, cup[0], convex_parts_a=True) > 0.85


def test_the_parts_are_the_same_arrays_every_time(cup):
    a, b = parts_of(cup), parts_of(cup)
    assert len(a) == len(b)
    for pa, pb in zip(a, b):
        np.testing.assert_array_equal(pa.vertices, pb.vertices)
        np.testing.assert_array_equal(pa.faces, pb.faces)


def test_the_part_budget_holds(cup):
    assert len(parts_of(cup, max_parts=SECTORS)) <= SECTORS


@pytest.mark.parametrize("container_parts", ["shell", "coacd"])
def test_a_hollow_object_gets_shell_parts_only_when_the_config_says_so(cup, container_parts,
                                                                       tmp_path):
    _, grid = cup
    collision = dataclasses.replace(CollisionConfig(), container_parts=container_parts)
    decomposition = dataclasses.replace(DecompositionConfig(), workers=1,
                                        cache_dir=str(tmp_path))
    hollow, solid = build_objects_geometry(
        [grid, grid], ["a", "b"], MeshConfig(), decomposition, 500.0, collision,
        shell_axes=[AXIS, None])
    assert (SHELL_PARTS in hollow.flags) == (container_parts == "shell")
    assert SHELL_PARTS not in solid.flags
    # mass follows the parts written
    volume = sum(p.volume for p in hollow.collision_parts)
    assert hollow.mass.mass == pytest.approx(500.0 * volume, rel=1e-6)


def test_a_built_cup_holds_a_ball_dropped_into_it(tmp_path):
    """The whole build of a rendered open cup: a ball dropped over its opening comes to rest
    inside it, low, not on a false floor at the rim."""
    import mujoco

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "perception"))
    from perception_scenes import Cup, Scene, render_scene
    from real2sim.config import BuildConfig
    from real2sim.pipeline import build_scene_from_frame

    cup = Cup(center_xy=(0.0, 0.02), radius=0.05, height=0.08, wall=0.004, base=0.006,
              rgb=(0.8, 0.2, 0.2))
    frame, _, _ = render_scene(Scene(shapes=[cup], size=(320, 240), focal_px=300.0),
                               noise_m=0.0005, seed=3)
    cfg = dataclasses.replace(BuildConfig(), backend="geometric", decomposition=dataclasses.replace(
        DecompositionConfig(), cache_dir=str(tmp_path / "cache")))
    result = build_scene_from_frame(frame, cfg, tmp_path / "scene")
    hollow = [obj for obj in result.objects if SHELL_PARTS in obj.flags]
    assert len(hollow) == 1, [obj.flags for obj in result.objects]
    spec = mujoco.MjSpec.from_file(str(result.out_dir / "scene.xml"))
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    table = data.geom("table_collision")
    up = table.xmat.reshape(3, 3)[:, 2]
    table_top = table.xpos + up * model.geom("table_collision").size[2]
    centre = data.body(hollow[0].name).xpos.copy()
    ball = spec.worldbody.add_body(name="ball", pos=(centre + 0.1 * up).tolist())
    ball.add_freejoint()
    ball.explicitinertial, ball.mass = True, 0.02
    ball.inertia = [0.4 * 0.02 * 0.012 ** 2] * 3
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.012, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(int(1.5 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    rest = data.body("ball").xpos - table_top
    height = float(rest @ up)
    # on the cup's floor (6 mm thick) or near it: far below a false floor at the rim (92 mm)
    assert height < 0.04, height
    offset = data.body("ball").xpos - data.body(hollow[0].name).xpos
    assert np.linalg.norm(offset - (offset @ up) * up) < cup.radius


@pytest.mark.parametrize("change, key", [({"container_parts": "wedges"}, "container_parts"),
                                         ({"shell_max_parts": 4}, "shell_max_parts")])
def test_bad_shell_settings_are_refused_by_name(change, key):
    from real2sim.errors import ConfigError
    from real2sim.geometry.primitives import check_collision_config
    with pytest.raises(ConfigError, match=f"collision.{key}"):
        check_collision_config(dataclasses.replace(CollisionConfig(), **change))
