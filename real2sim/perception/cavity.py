"""The inside of an open container (a bowl, a cup, a mug, a pan, a plate), emptied.

Carving and the completion net both fill whatever the photo hides, so a bowl seen from the side
becomes a solid dome: its hidden inside is filled behind the near rim. Here an object whose top
is a round rim with observed points inside it and clearly below it is taken as a container that
is (close to) a surface of revolution about the rim's axis: how deep the inside reaches at each
radius is read from the inner surface the camera saw through the opening (mostly the far wall
and the floor), and every voxel above that depth is emptied; a floor the camera did not see is
carried down to just above the object's bottom. The wall the camera saw stays, and so does a
skin along the completed grid's own outside; the hidden near side is emptied by the symmetry.
Then, where the seen walls lie near the emptied inside, the walls are thinned: what lies
farther from the inside than a few voxels goes (a bowl's carving or completion fills under
its wall down to the table), except the foot under the floor it stands on.

Why: the truth of a bowl or a cup is a 2-6 mm shell; a filled one has a tenth of the volume IoU
of a shell (docs/results.md, "Session 14"), holds nothing a robot puts in it and weighs 3-10x
too much. Containers that are not round (a rectangular tray) are left as they are.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from real2sim.perception.completion import occupied_points_table
from real2sim.types import ObjectEstimate, OccupancyGrid, OrientedBox, PerceptionResult

RIM_BAND_M = 0.004  # points this close to the object's top seed the rim
TOP_QUANTILE = 0.995  # the top: a high quantile of the heights, not one stray point
PLANE_TRIALS = 200  # random triples tried for the rim's plane (seeded: deterministic)
RIM_WINDOW = 0.3  # rim candidates: the highest point of each sector within this share of R
RIM_SECTORS = 36  # 10 deg sectors around the seed circle's centre ...
MIN_RIM_SECTORS = 15  # ... of which the rim must cover 150 deg (clutter hides the rest)
RIM_PLANE_M = 0.003  # rim points lie this close to the rim's plane
RIM_SPREAD = 0.1  # and within this share of the radius of its circle
MAX_TILT_DEG = 30.0
MIN_RADIUS_M, MAX_RADIUS_M = 0.02, 0.20
MIN_DEPTH_M = 0.008  # the inside reaches this far below the rim (3-4x the depth noise)
MIN_INSIDE_POINTS = 40  # observed inner points that deep
FLOOR_SEEN = 0.5  # inner points this close to the axis near the floor: the floor was seen
BASE_M = 0.004  # an unseen floor is put this far above the object's bottom
OPENING = 0.85  # a ray through the opening crosses the rim plane inside this share of R
RADIUS_QUANTILE = 0.8  # the wall's radius near an unseen floor: this quantile of its points
DEPTH_QUANTILE = 0.5  # how deep the inside reaches at a radius: this quantile of its points
WALL_VOXELS = 1.0  # voxels kept inside the seen inner surface (a 2-4 mm shell is under a voxel)
SHELL_VOXELS = 1.5  # and this much of the grid's own outside wall and floor
FAR_VOXELS = 3.0  # seen points farther than this from the air are far from a thin wall
# (on dev objects found hollow, 0.00-0.09 of a container's seen points, 0.14-0.82 of a disk
# part's, a can's, a thick bowl's: docs/results.md "Session 30")
MAX_FAR_SHARE = 0.1  # walls are thinned only when at most this share of them is far
BASE_VOXELS = 2.0  # seen points this low are the foot's
FLAG = "hollow"


@dataclass
class Cavity:
    """The empty inside of a container, table frame.

    rim_center: (3,) the rim circle's centre, metres; axis: (3,) unit, the rim plane's normal
    (up); rim_radius_m: the rim circle. The inside seen: radii_m (B,) radial bin centres
    (increasing) and depths_m (B,) how far below the rim plane the inside reaches at each
    (never deeper outwards: a container narrows downwards). An unseen floor, carried down
    (find_cavity given the solid): the inside keeps inside wall_radius_m, the deepest seen
    wall's, down to bottom_depth_m (0, 0 when the floor was seen; a 10 deg narrowing made
    straight cups' insides too narrow to thin their walls: docs/results.md "Session 30").
    """

    rim_center: np.ndarray
    axis: np.ndarray
    rim_radius_m: float
    radii_m: np.ndarray
    depths_m: np.ndarray
    wall_radius_m: float = 0.0
    bottom_depth_m: float = 0.0

    def contains(self, points_table: np.ndarray, margin_m: float) -> np.ndarray:
        """(N,) bool: the (N, 3) table-frame points lie inside the cavity, at least margin_m
        from the inner surface (above the rim: over the seen inside)."""
        return self.holds(*axial_radial(points_table, self.rim_center, self.axis), margin_m)

    def holds(self, depth: np.ndarray, rho: np.ndarray, margin_m: float) -> np.ndarray:
        """contains() of points given by their (N,) depth below the rim plane and (N,)
        distance from the axis."""
        reach = np.interp(rho, self.radii_m, self.depths_m)
        seen = (rho < self.radii_m[-1] - margin_m) & (depth < reach - margin_m)
        carried = ((depth < self.bottom_depth_m - margin_m)
                   & (rho < self.wall_radius_m - margin_m))
        return seen | carried


def axial_radial(points_table: np.ndarray, centre: np.ndarray, axis: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(depth below the plane through centre (3,) normal to the unit axis (3,) (N,), distance
    from the axis (N,)) of (N, 3) points."""
    rel = points_table - centre
    height = rel @ axis
    return -height, np.linalg.norm(rel - height[:, None] * axis, axis=1)


def fit_circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle (Kasa's algebraic fit) through (N, 2) points: (centre (2,), radius)."""
    a = np.column_stack([2.0 * xy, np.ones(len(xy))])
    b = (xy ** 2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    centre = sol[:2]
    return centre, float(np.sqrt(max(sol[2] + centre @ centre, 0.0)))


def plane_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (3,) that span the plane normal to the unit axis (3,)."""
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def sector_of(offsets: np.ndarray) -> np.ndarray:
    """(N,) int in [0, RIM_SECTORS): the angular sector of (N, 2) offsets from a centre."""
    angle = np.arctan2(offsets[:, 1], offsets[:, 0])
    return np.minimum(((angle + np.pi) / (2 * np.pi) * RIM_SECTORS).astype(int),
                      RIM_SECTORS - 1)


def rim_candidates(points_table: np.ndarray) -> np.ndarray | None:
    """(S, 3) the highest point of each sector near the circle through the object's top
    points (a rim tilted by up to MAX_TILT_DEG shows only an arc in the top band), or None."""
    top_z = float(np.quantile(points_table[:, 2], TOP_QUANTILE))
    top = points_table[np.abs(points_table[:, 2] - top_z) <= RIM_BAND_M, :2]
    if len(top) < 5:
        return None
    centre, radius = fit_circle(top)
    if not MIN_RADIUS_M <= radius <= MAX_RADIUS_M:
        return None
    offsets = points_table[:, :2] - centre
    rho = np.linalg.norm(offsets, axis=1)
    near = np.abs(rho - radius) < RIM_WINDOW * radius
    sectors = sector_of(offsets[near])
    z = points_table[near, 2]
    best = np.full(RIM_SECTORS, -1)
    for k in np.unique(sectors):
        members = np.flatnonzero(sectors == k)
        best[k] = members[np.argmax(z[members])]
    picked = best[best >= 0]
    return points_table[near][picked] if len(picked) >= MIN_RIM_SECTORS else None


def plane_inliers(points: np.ndarray) -> np.ndarray:
    """(S,) bool: the points within RIM_PLANE_M of the plane through three of them that most
    points lie near (RANSAC; the sectors where the rim is hidden give a lower point)."""
    rng = np.random.default_rng(0)
    best = np.zeros(len(points), bool)
    for _ in range(PLANE_TRIALS):
        a, b, c = points[rng.choice(len(points), 3, replace=False)]
        normal = np.cross(b - a, c - a)
        norm = np.linalg.norm(normal)
        if norm < 1e-9:
            continue
        inliers = np.abs((points - a) @ (normal / norm)) < RIM_PLANE_M
        if inliers.sum() > best.sum():
            best = inliers
    return best


def fit_rim(points_table: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(centre (3,), axis (3,) up, radius) of a round rim at the top of the (N, 3) points, or
    None when the top is not a ring (a lid, a box's face, a dome's cap)."""
    rim = rim_candidates(points_table)
    if rim is None:
        return None
    rim = rim[plane_inliers(rim)]
    if len(rim) < MIN_RIM_SECTORS:
        return None
    mean = rim.mean(axis=0)
    axis = np.linalg.svd(rim - mean)[2][2]
    axis = axis if axis[2] > 0 else -axis
    if np.degrees(np.arccos(np.clip(axis[2], -1.0, 1.0))) > MAX_TILT_DEG:
        return None
    u, v = plane_basis(axis)
    in_plane = np.column_stack([(rim - mean) @ u, (rim - mean) @ v])
    centre_2d, radius = fit_circle(in_plane)
    if not MIN_RADIUS_M <= radius <= MAX_RADIUS_M:
        return None
    rho = np.linalg.norm(in_plane - centre_2d, axis=1)
    if np.quantile(np.abs(rho - radius), 0.9) > RIM_SPREAD * radius:
        return None
    if len(np.unique(sector_of(in_plane - centre_2d))) < MIN_RIM_SECTORS:
        return None
    return mean + centre_2d[0] * u + centre_2d[1] * v, axis, radius


def find_cavity(points_table: np.ndarray, camera_table: np.ndarray, bin_m: float,
                solid: tuple[OccupancyGrid, OrientedBox] | None = None) -> Cavity | None:
    """The cavity of the object with these (N, 3) observed table-frame points seen from
    camera_table (3,), or None when it is not an open round container; bin_m: radius bins.
    solid: the object's completed grid and its box, whose bottom an unseen floor is carried
    down to; None keeps the seen floor.

    A point below the rim plane is on the inside when the camera sees it through the opening:
    its ray to the camera crosses the rim plane inside the rim's circle (an outer wall point's
    ray crosses it outside, or the container itself would hide it)."""
    rim = fit_rim(points_table)
    if rim is None:
        return None
    centre, axis, radius = rim
    depth, rho = axial_radial(points_table, centre, axis)
    to_camera = camera_table - points_table
    rise = to_camera @ axis  # > 0: the camera is above the rim plane along the ray
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing = points_table + (depth / rise)[:, None] * to_camera
    _, crossing_rho = axial_radial(crossing, centre, axis)
    inner = (depth > 0.0) & (rise > 0.0) & (crossing_rho < OPENING * radius) & (rho < radius)
    if np.count_nonzero(inner & (depth > MIN_DEPTH_M)) < MIN_INSIDE_POINTS:
        return None
    depth, rho = depth[inner], rho[inner]
    n_bins = max(int(np.ceil(rho.max() / bin_m)), 1)
    which = np.minimum((rho / bin_m).astype(int), n_bins - 1)
    radii, depths = [], []
    for b in range(n_bins):
        in_bin = depth[which == b]
        if len(in_bin):
            radii.append((b + 0.5) * bin_m)
            depths.append(float(np.quantile(in_bin, DEPTH_QUANTILE)))
    depths = np.maximum.accumulate(np.array(depths)[::-1])[::-1]
    cavity = Cavity(rim_center=centre, axis=axis, rim_radius_m=radius,
                    radii_m=np.array(radii), depths_m=depths)
    deepest = float(np.quantile(depth, DEPTH_QUANTILE))
    near_floor = depth > deepest - 2 * bin_m
    if solid is not None and not np.any(near_floor & (rho < FLOOR_SEEN * radius)):
        cavity.wall_radius_m = float(np.quantile(rho[near_floor], RADIUS_QUANTILE))
        cavity.bottom_depth_m = bottom_depth(*solid, cavity) - BASE_M
    return cavity


def cylindrical(cavity: Cavity, points_table: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(depth below the rim plane, distance from the axis, sector index) of (N, 3) points."""
    depth, rho = axial_radial(points_table, cavity.rim_center, cavity.axis)
    u, v = plane_basis(cavity.axis)
    rel = points_table - cavity.rim_center
    return depth, rho, sector_of(np.column_stack([rel @ u, rel @ v]))


def kept_shell(occupied: np.ndarray, depth: np.ndarray, rho: np.ndarray, sector: np.ndarray,
               voxel_m: float) -> np.ndarray:
    """(N,) bool: voxels within SHELL_VOXELS of the grid's own outside, along the radius (in
    each sector and depth bin) or along the axis (in each sector and radius bin). The cavity
    never takes these: the rim's circle and the symmetry are estimates, and a hidden wall or
    floor the completion put nearer the axis than the seen one must keep a skin."""
    keep = np.zeros(len(depth), bool)
    shell = SHELL_VOXELS * voxel_m
    for along, across in ((rho, depth), (depth, rho)):
        bins = np.floor(across / voxel_m).astype(np.int64)
        bins -= bins.min()
        key = sector * (bins.max() + 1) + bins
        outer = np.full(key.max() + 1, -np.inf)
        np.maximum.at(outer, key[occupied], along[occupied])
        keep |= along > outer[key] - shell
    return keep


def hollow_grid(grid: OccupancyGrid, box: OrientedBox, cavity: Cavity,
                points_table: np.ndarray | None = None, wall_voxels: float = 0.0
                ) -> OccupancyGrid:
    """The grid (box frame) with the voxels whose centres lie in the cavity set to 0:
    WALL_VOXELS inside the seen inner surface, and never the shell along the grid's own
    outside (kept_shell). With wall_voxels > 0 and the object's observed (N, 3) table-frame
    points_table, a container whose seen walls lie near its air (far_share) also loses what
    lies farther than wall_voxels from the air, except its foot (foot_radius)."""
    rho, empty, air = cavity_voxels(grid, box, cavity)
    if wall_voxels > 0 and points_table is not None:
        distance = distance_to_air(air.reshape(grid.occupancy.shape))
        if far_share(distance, grid, box, points_table) <= MAX_FAR_SHARE:
            beyond = distance.reshape(-1) > wall_voxels
            empty |= beyond & (rho > foot_radius(cavity, grid.voxel_size))
    return OccupancyGrid(np.where(empty.reshape(grid.occupancy.shape), 0.0,
                                  grid.occupancy).astype(np.float32),
                         grid.origin_box, grid.voxel_size)


def cavity_voxels(grid: OccupancyGrid, box: OrientedBox, cavity: Cavity
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per voxel of the grid (box frame), flat: (distance from the cavity's axis, emptied by
    the cavity (WALL_VOXELS inside the seen inner surface, never the kept_shell), the
    container's air: the emptied voxels and the free ones inside the cavity)."""
    centers_table = grid.centers_box() @ box.rotation.T + box.center
    occupied = grid.occupancy.reshape(-1) > 0.5
    depth, rho, sector = cylindrical(cavity, centers_table)
    empty = (cavity.holds(depth, rho, WALL_VOXELS * grid.voxel_size)
             & ~kept_shell(occupied, depth, rho, sector, grid.voxel_size))
    return rho, empty, cavity.holds(depth, rho, 0.0) & (empty | ~occupied)


def distance_to_air(air: np.ndarray) -> np.ndarray:
    """(X, Y, Z) float: each voxel's distance (voxels, centre to centre) to the nearest voxel of
    the container's air (X, Y, Z) bool; infinite when there is none."""
    if not air.any():
        return np.full(air.shape, np.inf)
    return ndimage.distance_transform_edt(~air)


def far_share(distance: np.ndarray, grid: OccupancyGrid, box: OrientedBox,
              points_table: np.ndarray) -> float:
    """Share of the observed (N, 3) table-frame points, less those within BASE_VOXELS of the
    table (the foot keeps its material anyway), in voxels farther than FAR_VOXELS from the
    air: a container's seen walls lie near it, a solid with a recess (a disk part, a can's
    lid) shows faces far from it."""
    points_table = points_table[points_table[:, 2] >= BASE_VOXELS * grid.voxel_size]
    if len(points_table) == 0:
        return 1.0
    local = (points_table - box.center) @ box.rotation
    index = np.rint((local - grid.origin_box) / grid.voxel_size).astype(int)
    index = np.clip(index, 0, np.array(distance.shape) - 1)
    return float(np.mean(distance[tuple(index.T)] > FAR_VOXELS))


def foot_radius(cavity: Cavity, voxel_m: float) -> float:
    """Radius about the axis of what the container stands on: under its floor, the inside's
    deepest part (the foot of a bowl or a plate is under its floor)."""
    if cavity.bottom_depth_m > 0.0:
        return max(cavity.wall_radius_m, voxel_m)
    deep = cavity.depths_m >= cavity.depths_m.max() - voxel_m
    return float(cavity.radii_m[deep].max()) + 0.5 * voxel_m


def bottom_depth(grid: OccupancyGrid, box: OrientedBox, cavity: Cavity) -> float:
    """Depth below the cavity's rim plane of the lowest occupied voxel centre of the grid."""
    depth, _ = axial_radial(occupied_points_table(grid, box), cavity.rim_center, cavity.axis)
    return float(depth.max()) if len(depth) else 0.0


def hollow_containers(objects: list[ObjectEstimate], camera_table: np.ndarray,
                      bin_m: float, wall_voxels: float = 0.0) -> None:
    """Empty the inside of every object that is an open round container, in place: its grid
    and the carving kept for the fallback (ObjectEstimate.carved), their walls thinned to
    wall_voxels (hollow_grid); flag "hollow", and the rim's centre and axis as
    ObjectEstimate.hollow_axis (its collision parts follow them)."""
    for obj in objects:
        cavity = find_cavity(obj.points_table, camera_table, bin_m, (obj.grid, obj.box))
        if cavity is None:
            continue
        obj.grid = hollow_grid(obj.grid, obj.box, cavity, obj.points_table, wall_voxels)
        if obj.carved is not None:
            carved_box, carved_grid = obj.carved
            obj.carved = (carved_box, hollow_grid(carved_grid, carved_box, cavity,
                                                  obj.points_table, wall_voxels))
        obj.flags = sorted(set(obj.flags) | {FLAG})
        obj.hollow_axis = (cavity.rim_center, cavity.axis)


def hollow_perception(result: PerceptionResult, bin_m: float, wall_voxels: float = 0.0
                      ) -> PerceptionResult:
    """hollow_containers on a backend's result, seen from its camera; timed as "hollow"."""
    t0 = time.perf_counter()
    hollow_containers(result.objects, result.table.table_from_cam[:3, 3], bin_m, wall_voxels)
    result.timings_s["hollow"] = time.perf_counter() - t0
    return result
