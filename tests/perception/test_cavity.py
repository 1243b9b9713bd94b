"""Open round containers are emptied inside (perception/cavity.py); closed shapes are not."""
import numpy as np
import pytest

from real2sim.config import PerceptionConfig
from real2sim.perception.cavity import FLAG, find_cavity, hollow_perception
from real2sim.perception.completion import occupied_points_table
from real2sim.perception.geometric import carve_object, perceive_geometric
from real2sim.types import ObjectEstimate

from perception_scenes import Box, Cup, Cylinder, Scene, render_scene

CFG = PerceptionConfig()
SIZE = dict(size=(320, 240), focal_px=300.0)


def perceived(shape, noise_m: float = 0.0):
    """The geometric perception of one rendered shape, as one carved object: all of the
    shape's points (the segmentation may cut an untextured cup's inside from its outside,
    which is not what these tests are about)."""
    frame, _, _ = render_scene(Scene(shapes=[shape], **SIZE), noise_m=noise_m, seed=3)
    result = perceive_geometric(frame, CFG, complete=True)
    assert result.objects
    parts = result.objects
    points = np.vstack([o.points_table for o in parts])
    box, grid = carve_object(points, result.table, frame, CFG)
    result.objects = [ObjectEstimate(points_table=points,
                                     colors=np.vstack([o.colors for o in parts]),
                                     pixel_indices=np.concatenate([o.pixel_indices
                                                                   for o in parts]),
                                     box=box, grid=grid)]
    return result


@pytest.mark.parametrize("noise_m", [0.0, 0.001])
def test_an_open_cup_is_emptied_inside_and_keeps_its_wall_and_floor(noise_m):
    cup = Cup(center_xy=(0.0, 0.02), radius=0.04, height=0.09, wall=0.004, base=0.006,
              rgb=(0.8, 0.2, 0.2))
    result = perceived(cup, noise_m)
    before = occupied_points_table(result.objects[0].grid, result.objects[0].box)
    hollow_perception(result, CFG.completion_voxel_m)
    obj = result.objects[0]
    after = occupied_points_table(obj.grid, obj.box)
    assert FLAG in obj.flags
    rho = lambda p: np.hypot(p[:, 0] - cup.center_xy[0], p[:, 1] - cup.center_xy[1])  # noqa: E731
    # the carving fills the inside the near wall hides; hollowed, the inside is empty ...
    inside = lambda p: (rho(p) < 0.025) & (p[:, 2] > 0.02) & (p[:, 2] < 0.08)  # noqa: E731
    assert np.count_nonzero(inside(before)) > 200
    assert np.count_nonzero(inside(after)) < 0.05 * np.count_nonzero(inside(before))
    # ... while the wall all round (the hidden near side by the symmetry too) and the floor stay
    wall = after[(rho(after) > 0.032) & (after[:, 2] > 0.02) & (after[:, 2] < 0.08)]
    near = wall[wall[:, 1] < cup.center_xy[1] - 0.03]
    far = wall[wall[:, 1] > cup.center_xy[1] + 0.03]
    assert len(near) > 50 and len(far) > 50
    assert np.count_nonzero((rho(after) < 0.02) & (after[:, 2] < 0.008)) > 20
    assert len(after) < 0.75 * len(before)  # walls 2-3 voxels thick: a 4 mm shell is one voxel


@pytest.mark.parametrize("shape", [
    Cylinder(center_xy=(0.0, 0.02), radius=0.035, height=0.1, rgb=(0.2, 0.6, 0.3)),
    Box(center_xy=(0.0, 0.02), extents=(0.08, 0.06, 0.05), yaw_deg=25.0, rgb=(0.3, 0.3, 0.8)),
    # a shallow tray-like recess under MIN_DEPTH_M is not a container
    Cup(center_xy=(0.0, 0.02), radius=0.04, height=0.05, wall=0.006, base=0.045,
        rgb=(0.8, 0.6, 0.2)),
], ids=["can", "box", "shallow_recess"])
def test_closed_shapes_are_not_hollowed(shape):
    result = perceived(shape, 0.001)
    before = result.objects[0].grid.occupancy.copy()
    hollow_perception(result, CFG.completion_voxel_m)
    obj = result.objects[0]
    assert FLAG not in obj.flags
    np.testing.assert_array_equal(obj.grid.occupancy, before)


def test_the_cavity_follows_the_rim_and_the_seen_floor():
    cup = Cup(center_xy=(0.01, 0.0), radius=0.05, height=0.07, wall=0.005, base=0.008,
              rgb=(0.9, 0.9, 0.9))
    result = perceived(cup)
    cavity = find_cavity(result.objects[0].points_table, result.table.table_from_cam[:3, 3],
                         CFG.completion_voxel_m)
    assert cavity is not None
    np.testing.assert_allclose(cavity.rim_center[:2], cup.center_xy, atol=0.002)
    assert cavity.rim_radius_m == pytest.approx(cup.radius, abs=0.003)
    assert np.degrees(np.arccos(cavity.axis[2])) < 2.0
    # the floor is seen from this camera: the inside reaches it, not deeper
    assert cavity.depths_m[0] == pytest.approx(cup.height - cup.base, abs=0.004)
    assert cavity.bottom_depth_m == 0.0


@pytest.mark.parametrize("on", [True, False])
def test_both_backends_hollow_only_when_the_config_says_so(on):
    from dataclasses import replace

    from real2sim.backends import finished
    from real2sim.config import BuildConfig
    cup = Cup(center_xy=(0.0, 0.02), radius=0.04, height=0.09, wall=0.004, base=0.006,
              rgb=(0.8, 0.2, 0.2))
    result = perceived(cup)
    carved = result.objects[0].grid.occupancy.copy()
    result.objects[0].carved = (result.objects[0].box, result.objects[0].grid)  # a fallback
    finished(result, BuildConfig(perception=replace(CFG, hollow_containers=on)))
    obj = result.objects[0]
    assert (FLAG in obj.flags) == on
    assert (obj.grid.occupancy.sum() < 0.9 * carved.sum()) == on
    # the carving kept for the build's fallback is emptied with it
    np.testing.assert_array_equal(obj.carved[1].occupancy, obj.grid.occupancy)


def test_the_cavity_never_takes_the_grids_own_outside_skin():
    """A cavity wider and deeper than the solid (the symmetry's guess for a hidden wall) still
    leaves a wall and a floor along the grid's outside."""
    from real2sim.perception.cavity import Cavity, hollow_grid
    from real2sim.types import OccupancyGrid, OrientedBox
    voxel = 0.004
    shape = (21, 21, 21)
    origin = -np.array(shape, float) // 2 * voxel
    grid = OccupancyGrid(np.zeros(shape, np.float32), origin, voxel)
    centres = grid.centers_box()
    rho = np.hypot(centres[:, 0], centres[:, 1])
    solid = (rho < 0.03) & (np.abs(centres[:, 2]) < 0.03)
    grid.occupancy[...] = solid.reshape(shape)
    box = OrientedBox(center=np.array([0.0, 0.0, 0.03]), rotation=np.eye(3),
                      extents=np.full(3, 0.06))
    cavity = Cavity(rim_center=np.array([0.0, 0.0, 0.06]), axis=np.array([0.0, 0.0, 1.0]),
                    rim_radius_m=0.05, radii_m=np.array([0.002, 0.05]),
                    depths_m=np.array([0.07, 0.07]))  # reaches past the solid's side and bottom
    hollowed = hollow_grid(grid, box, cavity).occupancy.reshape(-1) > 0.5
    assert np.count_nonzero(hollowed) < 0.6 * np.count_nonzero(solid)
    # every column of the solid keeps its bottom voxel, every ring its outermost voxels
    bottom = solid & (centres[:, 2] < -0.03 + voxel)
    assert np.all(hollowed[bottom])
    outer = solid & (rho > 0.03 - voxel)
    assert np.all(hollowed[outer])
    assert not np.any(hollowed[solid & (rho < 0.015) & (centres[:, 2] > -0.015)])


def test_thin_walls_keep_a_cup_a_shell_that_stands():
    """Thinned, a carved cup loses material away from its air, while its wall all round and
    its floor stay next to the air and its bottom still reaches the table."""
    cup = Cup(center_xy=(0.01, 0.0), radius=0.05, height=0.07, wall=0.005, base=0.008,
              rgb=(0.9, 0.9, 0.9))
    kept = {}
    for wall_voxels in (0.0, 1.75):
        result = perceived(cup, 0.001)
        hollow_perception(result, CFG.completion_voxel_m, wall_voxels)
        kept[wall_voxels] = occupied_points_table(result.objects[0].grid, result.objects[0].box)
    thick, thin = kept[0.0], kept[1.75]
    assert len(thin) < 0.8 * len(thick)
    offset = thin[:, :2] - cup.center_xy
    rho = np.hypot(*offset.T)
    angle = np.degrees(np.arctan2(offset[:, 1], offset[:, 0]))
    wall = rho > cup.radius - 0.012
    for lo in range(-180, 180, 30):  # every 30 deg of the wall at every height keeps voxels
        for z in (0.02, 0.04, 0.06):
            assert np.any(wall & (angle >= lo) & (angle < lo + 30)
                          & (np.abs(thin[:, 2] - z) < 0.01)), (lo, z)
    assert np.count_nonzero((rho < 0.02) & (thin[:, 2] < cup.base + 0.004)) > 20  # the floor
    assert thin[:, 2].min() < CFG.completion_voxel_m  # it stands on the table
    assert np.percentile(rho[thin[:, 2] > 0.02], 5) > cup.radius - 0.02  # no thick wall


@pytest.mark.parametrize("seen", ["rim", "faces"])
def test_only_walls_seen_near_the_air_are_thinned(seen):
    """A solid cylinder with a round recess: seen only round the recess (a container's view)
    its material away from the recess goes, except under the recess's floor (its foot); with
    its top and side faces seen far from the recess (a disk part, a can's lid) it all stays."""
    from real2sim.perception.cavity import Cavity, hollow_grid
    from real2sim.types import OccupancyGrid, OrientedBox
    voxel = 0.004
    shape = (31, 31, 16)
    origin = -(np.array(shape, float) // 2) * voxel
    grid = OccupancyGrid(np.zeros(shape, np.float32), origin, voxel)
    box = OrientedBox(center=np.array([0.0, 0.0, 0.03]), rotation=np.eye(3),
                      extents=np.array([0.124, 0.124, 0.064]))
    centres = grid.centers_box() @ box.rotation.T + box.center  # table frame
    rho = np.hypot(centres[:, 0], centres[:, 1])
    solid = (rho < 0.06) & (centres[:, 2] > 0.0) & (centres[:, 2] < 0.06)
    grid.occupancy[...] = solid.reshape(shape)
    cavity = Cavity(rim_center=np.array([0.0, 0.0, 0.06]), axis=np.array([0.0, 0.0, 1.0]),
                    rim_radius_m=0.03, radii_m=np.array([0.002, 0.026]),
                    depths_m=np.array([0.03, 0.03]))
    angle = np.linspace(0, 2 * np.pi, 90, endpoint=False)
    ring = lambda r, z: np.column_stack([r * np.cos(angle), r * np.sin(angle),  # noqa: E731
                                         np.full(len(angle), z)])
    points = np.vstack([ring(0.028, 0.045), ring(0.01, 0.031), ring(0.031, 0.06)])
    if seen == "faces":
        points = np.vstack([points, ring(0.05, 0.06), ring(0.06, 0.03), ring(0.06, 0.015)])
    after = hollow_grid(grid, box, cavity, points, 1.75).occupancy.reshape(-1) > 0.5
    recess = solid & (rho < 0.02) & (centres[:, 2] > 0.04)
    assert not np.any(after[recess])
    outer = solid & (rho > 0.05) & (centres[:, 2] > 0.02)
    if seen == "faces":
        assert np.all(after[outer])
    else:
        assert not np.any(after[outer])
        assert np.all(after[solid & (rho < 0.02) & (centres[:, 2] < 0.02)])  # the foot
