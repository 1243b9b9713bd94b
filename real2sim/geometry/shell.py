"""Convex parts of a hollow container's shell: wedges of its wall and floor cut about its axis.

CoACD, capped at decomposition.max_convex_hull parts, gives a hollow bowl hulls that span part
of its inside again (docs/results.md, "Session 27"), so what a robot drops into the bowl rests
on a false floor. A container hollowed by perception/cavity.py is close to a surface of
revolution about a known axis, so its shell is cut along that axis: first into SECTORS wedges,
then, greedily, the cell whose hull reaches farthest from the solid is halved (through the
axis, across it at a depth, or around it at a radius: the wall and the floor meet in an L, a
bowl's wall curves) until every hull stays within MAX_CONCAVITY_VOXELS of the solid or the
part budget is spent. A cell's hull covers the visual mesh's surface (subdivided to voxel-sized
edges) within MARGIN_VOXELS of the cell, so that neighbours meet without a gap, and the voxel
centres inside the visual mesh, so that no cut leaves a wall's inside uncovered.

Measured on 40 hollowed objects of dev builds (docs/results.md, "Session 28"): closer to the
visual mesh than CoACD on 39 of them, 15 % of the inside filled against 22 %, in 40 % of
CoACD's time.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError, cKDTree

from real2sim.geometry.decompose import sort_parts, to_valid_hull
from real2sim.geometry.primitives import SHELL_SECTORS
from real2sim.perception.cavity import axial_radial, plane_basis
from real2sim.types import OccupancyGrid

SECTORS = SHELL_SECTORS  # the first cut: 30 deg wedges (8 or 16 measured worse on dev data)
MARGIN_VOXELS = 0.25  # a cell takes the surface this far past its bounds, so neighbours meet
MAX_CONCAVITY_VOXELS = 1.0  # a cell whose hull reaches no farther from the solid is one part
MIN_WEDGE = np.radians(10.0)  # narrower wedges are cut across the axis only
SPLIT_AT = (0.5,)  # quantiles of a cell's points tried as cuts, beside its hull's farthest point
MIN_POINTS = 12  # a cell with fewer surface points is not cut further
MIN_PART_VOXELS = 0.05  # a sliver under this share of a voxel's volume is dropped


@dataclass
class _Cell:
    """Points of one cell: surface (indices into the surface points, with the margin) and
    solid (indices into the occupied voxel centres, without), the wedge it spans about the
    axis (start and width, radians), how far its hull reaches from the solid (concavity_m:
    about 0 for a convex piece) and the hull's volume, m^3."""

    surface: np.ndarray
    solid: np.ndarray
    start: float
    width: float
    concavity_m: float = 0.0
    hull_m3: float = 0.0
    notch: np.ndarray | None = None  # (2,) depth and radius of the hull's point farthest out


class _Shell:
    """The points of a container in cylindrical coordinates about its axis, and cells of them."""

    def __init__(self, surface: np.ndarray, occupied: np.ndarray,
                 centre: np.ndarray, axis: np.ndarray, margin_m: float):
        self.surface, self.occupied, self.margin = surface, occupied, margin_m
        self.centre, self.axis = centre, axis
        # every point of the solid is within sqrt(3)/2 voxel of a solid voxel centre or a
        # surface point, so the distance to those tells a hull's empty reach from its inside
        self.tree = cKDTree(np.vstack([surface, occupied]))
        depth, self.flat, rho = cylindrical_frame(surface, centre, axis)
        solid_depth, solid_flat, solid_rho = cylindrical_frame(occupied, centre, axis)
        self.coords = np.column_stack([depth, rho])
        self.solid_coords = np.column_stack([solid_depth, solid_rho])
        self.solid_angle = np.arctan2(solid_flat[:, 1], solid_flat[:, 0])

    def cell(self, surface_idx: np.ndarray, solid_idx: np.ndarray, start: float,
             width: float) -> _Cell:
        """The cell of these points; its hull covers the surface and the solid voxel centres."""
        cell = _Cell(surface_idx, solid_idx, start, width)
        points = np.vstack([self.surface[surface_idx], self.occupied[solid_idx]])
        if len(points) < 4 or len(surface_idx) < 4:
            return cell
        try:
            hull = ConvexHull(points)
        except QhullError:  # flat: nothing to cut
            return cell
        samples = facet_samples(points[hull.simplices])
        outside = self.distance_outside(samples)
        far = int(np.argmax(outside))
        cell.concavity_m = max(float(outside[far]), 0.0)
        depth, _, rho = cylindrical_frame(samples[far:far + 1], self.centre, self.axis)
        cell.notch = np.array([depth[0], rho[0]])
        cell.hull_m3 = float(hull.volume)
        return cell

    def distance_outside(self, points: np.ndarray) -> np.ndarray:
        """(N,) distance of (N, 3) points from the solid's points, metres."""
        return self.tree.query(points)[0]

    def sectors(self, count: int) -> list[_Cell]:
        """The container cut into `count` equal wedges about its axis."""
        width = 2 * np.pi / count
        angle = np.mod(self.solid_angle + np.pi, 2 * np.pi)
        which = np.minimum((angle / width).astype(int), count - 1)
        every = np.arange(len(self.surface))
        out = []
        for k in range(count):
            start = -np.pi + k * width
            near = wedge_distance(self.flat, start, width) <= self.margin
            out.append(self.cell(every[near], np.flatnonzero(which == k), start, width))
        return out

    def angular_halves(self, cell: _Cell) -> tuple[_Cell, _Cell]:
        """The cell cut in two by the half-plane(s) through the axis that halve its wedge."""
        half = cell.width / 2
        out = []
        for start in (cell.start, cell.start + half):
            near = wedge_distance(self.flat[cell.surface], start, half) <= self.margin
            angle = np.mod(self.solid_angle[cell.solid] - start, 2 * np.pi)
            out.append(self.cell(cell.surface[near], cell.solid[angle < half], start, half))
        return out[0], out[1]

    def axial_halves(self, cell: _Cell, dim: int, cut: float) -> tuple[_Cell, _Cell]:
        """The cell cut at depth (dim 0) or distance from the axis (dim 1) `cut`, metres."""
        values = self.coords[cell.surface, dim]
        inner = self.solid_coords[cell.solid, dim]
        return (self.cell(cell.surface[values <= cut + self.margin], cell.solid[inner <= cut],
                          cell.start, cell.width),
                self.cell(cell.surface[values >= cut - self.margin], cell.solid[inner > cut],
                          cell.start, cell.width))

    def best_cut(self, cell: _Cell) -> tuple[_Cell, _Cell] | None:
        """The cut of the cell (through the axis, across it, or around it) whose halves are
        least concave, then hold the least hull volume; None when none is less concave."""
        options = [self.angular_halves(cell)] if cell.width > MIN_WEDGE else []
        for dim in (0, 1):
            values = self.coords[cell.surface, dim]
            cuts = np.append(np.quantile(values, SPLIT_AT), cell.notch[dim])
            options += [self.axial_halves(cell, dim, cut) for cut in np.unique(cuts)]
        best, best_key = None, (cell.concavity_m, cell.hull_m3)
        for low, high in options:
            if min(len(low.surface), len(high.surface)) < 4:
                continue
            key = (max(low.concavity_m, high.concavity_m), low.hull_m3 + high.hull_m3)
            if key < best_key:
                best, best_key = (low, high), key
        return best


# barycentric weights of the points sampled on each hull facet (edge midpoints, centroid and
# the points between; its corners are the cell's own points): where a hull spans empty space,
# its facets do
_BARY = np.array([[.5, .5, 0], [0, .5, .5], [.5, 0, .5],
                  [1 / 3, 1 / 3, 1 / 3], [2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6],
                  [1 / 6, 1 / 6, 2 / 3]])


def facet_samples(triangles: np.ndarray) -> np.ndarray:
    """(7 F, 3) points on the (F, 3, 3) triangles."""
    return np.einsum("kj,fjd->fkd", _BARY, triangles).reshape(-1, 3)


def inside_visual(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(N,) bool: the (N, 3) points lie inside the watertight mesh (open3d's ray parity:
    the voxel centres above the grid's level are not the solid the blurred, smoothed and
    repaired visual mesh encloses)."""
    from real2sim.native import load_open3d, raycasting_scene
    query = load_open3d().core.Tensor(points.astype(np.float32))
    return raycasting_scene([mesh]).compute_occupancy(query).numpy() > 0.5


def cylindrical_frame(points: np.ndarray, centre: np.ndarray, axis: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(depth below the plane through centre normal to axis (N,), in-plane offsets (N, 2),
    distance from the axis (N,)) of (N, 3) points; axis unit, pointing out of the opening."""
    depth, rho = axial_radial(points, centre, axis)
    u, v = plane_basis(axis)
    rel = points - centre
    return depth, np.column_stack([rel @ u, rel @ v]), rho


def wedge_distance(flat: np.ndarray, start: float, width: float) -> np.ndarray:
    """(N,) in-plane distance of (N, 2) offsets from the wedge between the angles start and
    start + width (radians): 0 inside."""
    if width >= 2 * np.pi:
        return np.zeros(len(flat))
    angle = np.mod(np.arctan2(flat[:, 1], flat[:, 0]) - start, 2 * np.pi)
    out = np.full(len(flat), np.inf)
    for edge in (start, start + width):
        e = np.array([np.cos(edge), np.sin(edge)])
        along = flat @ e
        across = np.abs(flat[:, 0] * e[1] - flat[:, 1] * e[0])
        out = np.minimum(out, np.where(along >= 0, across, np.linalg.norm(flat, axis=1)))
    return np.where(angle <= width, 0.0, out)


def shell_parts(mesh: trimesh.Trimesh, grid: OccupancyGrid, centre: np.ndarray,
                axis: np.ndarray, max_parts: int, max_vertices: int
                ) -> list[trimesh.Trimesh]:
    """Convex parts (box frame, sorted as CoACD's) of the hollow container whose visual mesh
    and grid (box frame) are given; centre (3,) a point on its axis, axis (3,) unit, out of the
    opening (both box frame). At most max_parts parts, each with at most max_vertices vertices;
    [] when the shell gives no solid part.

    Greedy: the most concave cell is cut next (best_cut) until every cell's hull stays within
    MAX_CONCAVITY_VOXELS of the solid or max_parts are reached."""
    voxel = grid.voxel_size
    verts, _ = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, voxel, max_iter=12)
    candidates = grid.centers_box()[grid.occupancy.reshape(-1) > 0.0]
    shell = _Shell(np.unique(np.asarray(verts, float), axis=0),
                   candidates[inside_visual(mesh, candidates)], centre, axis,
                   MARGIN_VOXELS * voxel)
    heap, done = [], []
    for order, cell in enumerate(shell.sectors(SECTORS)):
        heapq.heappush(heap, (-cell.concavity_m, order, cell))
    order = SECTORS
    while heap:
        _, _, cell = heapq.heappop(heap)
        cut = None
        if (cell.concavity_m > MAX_CONCAVITY_VOXELS * voxel
                and len(heap) + len(done) + 1 < max_parts and len(cell.surface) >= MIN_POINTS):
            cut = shell.best_cut(cell)
        if cut is None:
            done.append(cell)
            continue
        for half in cut:
            order += 1
            heapq.heappush(heap, (-half.concavity_m, order, half))
    hulls = [to_valid_hull(np.vstack([shell.surface[c.surface], shell.occupied[c.solid]]),
                           max_vertices) for c in done]
    return sort_parts([h for h in hulls if is_solid_part(h, voxel)])


def is_solid_part(hull: trimesh.Trimesh | None, voxel_m: float) -> bool:
    """A hull worth a geom: at least MIN_PART_VOXELS of a voxel, and a closed solid when hulled
    again (as the mass and MuJoCo take it; a 0.1 mm sliver of a cut is not)."""
    return (hull is not None and hull.volume >= MIN_PART_VOXELS * voxel_m ** 3
            and hull.convex_hull.is_volume)
