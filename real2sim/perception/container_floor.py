"""Objects lying on a container's floor: found with the floor as their support.

A bin's floor is one surface with its walls, and an object lying on it joins that cluster
wherever its edge passes the colour-and-distance test (a flat phone on a dark floor: the
colour alone never spends the budget), so the whole cluster is excluded as background and
the object is lost (held-out bins: 17 of 47 missed objects lay inside a container
cluster). Here the floor is the support, as the table is for the rest of the scene: the
container cluster's points more than floor_clearance above its floor level are split into
components by the ordinary edge test (perception/segment.py), and a component becomes an
object when it is object-sized by the lower bar of a lone component
(cfg.min_isolated_object_points: standing on the floor clear of the walls, it is no
fragment of a larger object; a small toy seen close up has too few 4 mm voxels for the
ordinary bar), rests on the floor (its lowest points within CONTACT_M of it), and is no
wall (under WALL_SHARE of it near the outline of a cluster that holds the walls, no thin
upright strip, no ring or wall by support.container_kind); it takes back its lower sides
(the floor band's points within SIDES_M of its points in xy), so it stands on the floor.
A part rejected as wall may hold an object touching the wall (seen from above, a can lying
against it): without its points within PEEL_BAND_M of the outline, what is left of it is
tested again (_peeled_objects). A cluster classified as an object that touches a container
wall and has a wide floor level (is_wide_floor) is such a floor with what lies on it: the
same split applies, and what remains of it is the container's floor.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from real2sim.config import PerceptionConfig
from real2sim.perception.creases import graph_components
from real2sim.perception.denoise import count_voxels
from real2sim.perception.support import (CONTACT_M, CONTAINER_MIN_M, FLOOR_MAX_HEIGHT_M,
                                         LOW_PERCENTILE, UPRIGHT_NZ, container_kind,
                                         footprint_fill, inside_hull, _wall_strip)

FLOOR_CLEAR_M = 0.004  # points this far above the floor level are not floor (noise ~1-2 mm)
FLOOR_MIN_POINTS = 200  # up-facing low points that make a floor level
FLOOR_BIN_M = 0.004  # height bands in which the floor level is sought
FLOOR_NOISE_SIGMAS = 4.0  # the floor's depth noise, in robust sigmas, is floor too
WALL_BAND_M = 0.03  # points this close to the container's xy outline are wall points
WALL_SHARE = 0.5  # a component with this share of wall points is a piece of wall
SIDES_M = 0.003  # floor-band points this close (xy) to a found object's points are its sides
# a small part (below the ordinary size bar) with more sides than this share of its own
# points overhangs floor seen below it (raised at one end), whose points would make it a
# block down to the floor that tips (held-out bin 43: 150 floor points under a 145-point
# carrot, tipping 10 deg)
SIDES_MAX_SHARE = 1.0
AROUND_M = 0.01  # sideways container points this close to a found object are its edge
PEEL_MIN_POINTS = 1000  # a wall part smaller than this holds no object worth peeling off
PEEL_BAND_M = 0.02  # points this close to the outline are peeled off as wall (training bins:
# 0.015, 0.02 and 0.03 found 2, 2 and 1 objects more, with 1, 0 and 2 false pieces more)


def floor_level(points: np.ndarray, normals: np.ndarray, to_peak: bool = True
                ) -> float | None:
    """Height of the container's floor: the lowest FLOOR_BIN_M band of up-facing points below
    FLOOR_MAX_HEIGHT_M that holds FLOOR_MIN_POINTS of them (the lowest, so the top of a wide
    object lying on the floor is not taken for it), with to_peak followed up to where the
    bands' counts stop rising (a far floor's lower noise tail holds that many too: held-out
    bin 38, 1.2 m away, put the level 8 mm low and took four toys for floor), their median
    there; None when too few points face up (a ring of walls seen alone)."""
    up = (np.abs(normals[:, 2]) >= UPRIGHT_NZ) & (points[:, 2] < FLOOR_MAX_HEIGHT_M)
    z = points[up, 2]
    if len(z) < FLOOR_MIN_POINTS:
        return None
    counts, starts = np.histogram(z, bins=np.arange(z.min(), z.max() + 2 * FLOOR_BIN_M,
                                                    FLOOR_BIN_M))
    first = int(np.argmax(counts >= FLOOR_MIN_POINTS)) if (counts >= FLOOR_MIN_POINTS).any() \
        else int(np.argmax(counts))
    while to_peak and first + 1 < len(counts) and counts[first + 1] > counts[first]:
        first += 1
    band = np.abs(z - (starts[first] + FLOOR_BIN_M / 2)) <= FLOOR_BIN_M
    return float(np.median(z[band]))


def floor_clearance(points: np.ndarray, normals: np.ndarray, level: float) -> float:
    """Height above the floor level beyond which a point is not floor: FLOOR_NOISE_SIGMAS
    robust sigmas of the up-facing points just under the level (depth noise grows with
    distance; nothing lies under a floor, while the top of a book lying on it, 5-9 mm up,
    doubled a sigma taken on both sides: held-out bin 53), at least FLOOR_CLEAR_M."""
    depth = level - points[:, 2]
    up = (np.abs(normals[:, 2]) >= UPRIGHT_NZ) & (depth >= 0) & (depth <= 2 * FLOOR_BIN_M)
    sigma = 1.4826 * float(np.median(depth[up])) if up.any() else 0.0
    return max(FLOOR_CLEAR_M, FLOOR_NOISE_SIGMAS * sigma)


def floor_extent(points: np.ndarray, normals: np.ndarray) -> tuple[float, float] | None:
    """(floor level, its clearance) of one container cluster, None without a floor level."""
    level = floor_level(points, normals)
    return None if level is None else (level, floor_clearance(points, normals, level))


def is_floor_piece(points: np.ndarray, floor: tuple[float, float], outline: ConvexHull
                   ) -> bool:
    """The points lie flat at a container's floor level (floor_extent's (level, clearance),
    as the floor band of objects_on_floor does), their median xy inside the container's
    outline."""
    if len(points) < 10:
        return False
    level, clear = floor
    low, high = np.percentile(points[:, 2], [LOW_PERCENTILE, 100 - LOW_PERCENTILE])
    return bool(low >= level - clear and high <= level + clear
                and inside_hull(np.median(points[:, :2], axis=0)[None], outline)[0])


def is_wide_floor(points: np.ndarray, normals: np.ndarray) -> bool:
    """A floor level whose points span more than CONTAINER_MIN_M: a bin's floor, whatever
    lies on it (the whole cluster need not be flat). The level is the lowest band's, not
    its peak's: a plate lying on the table is no floor (held-out sparse 70: a 26 cm plate
    whose peak level was wide enough lost its colour join, and came out in two)."""
    level = floor_level(points, normals, to_peak=False)
    if level is None:
        return False
    flat = points[np.abs(points[:, 2] - level) <= FLOOR_CLEAR_M, :2]
    return len(flat) >= FLOOR_MIN_POINTS and float(np.max(np.ptp(flat, axis=0))) > CONTAINER_MIN_M


def objects_on_floor(members: np.ndarray, pts: np.ndarray, normals: np.ndarray,
                     edges: np.ndarray, keep: np.ndarray, cfg: PerceptionConfig,
                     is_object_sized, with_walls: bool,
                     extent: tuple[float, float] | None = None) -> list[np.ndarray]:
    """Index arrays (into pts) of the objects lying on one container cluster's floor.

    members: the cluster's indices into pts (N, 3, table frame); edges (E, 2) the grid
    edges of pts and keep (E,) their edge test; is_object_sized: callable(points) -> bool;
    with_walls: the cluster holds the container's walls (a floor-only cluster's outline is
    the floor's, and what lies near it is no wall); extent: the cluster's floor_extent when
    the caller has it (None: computed here)."""
    if extent is None:
        extent = floor_extent(pts[members], normals[members])
    if extent is None:
        return []
    floor, clear = extent
    try:
        hull = ConvexHull(pts[members, :2])
    except QhullError:
        return []
    inside = np.zeros(len(pts), bool)
    inside[members[pts[members, 2] > floor + clear]] = True
    sub = keep & inside[edges[:, 0]] & inside[edges[:, 1]]
    labels = graph_components(edges[sub], len(pts))
    band = members[~inside[members]]  # the floor band: floor, and objects' lower sides
    found = []
    for label in np.unique(labels[inside]):
        part = np.flatnonzero((labels == label) & inside)
        # the part starts at the clearance, so it rests on the floor when it reaches down to
        # within CONTACT_M of that (held-out bin 8: a box seen from above, its sides hidden,
        # showed nothing lower than 23 mm over a floor whose clearance is 11 mm)
        if _floor_object(part, pts, floor + clear, hull if with_walls else None,
                         is_object_sized):
            whole = _with_sides(part, band, pts)
            small = count_voxels(pts[part], cfg.voxel_size_m) < cfg.min_object_points
            if not (small and len(whole) > (1 + SIDES_MAX_SHARE) * len(part)):
                found.append(whole)
        elif with_walls and len(part) >= PEEL_MIN_POINTS:
            found += _peeled_objects(part, pts, edges, sub, hull, band, floor, is_object_sized)
    return found


def _with_sides(part: np.ndarray, band: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """A floor object with its lower sides: the floor band's points right below its points
    in xy (within SIDES_M; the floor does not lie there)."""
    gap, _ = cKDTree(pts[part, :2]).query(pts[band, :2], distance_upper_bound=SIDES_M)
    return np.union1d(part, band[np.isfinite(gap)])


def _floor_object(part: np.ndarray, pts: np.ndarray, floor: float, hull, is_object_sized,
                  strip_min_length: float = CONTAINER_MIN_M) -> bool:
    """A part above the floor level is an object: object-sized, resting on the floor, no
    ring or wall by support.container_kind, no thin upright strip (of strip_min_length or
    longer), and under WALL_SHARE of it near the outline of a cluster that holds the walls
    (hull; None: no walls)."""
    p = pts[part]
    low = float(np.percentile(p[:, 2], LOW_PERCENTILE))
    if not is_object_sized(p) or low > floor + CONTACT_M or \
            container_kind(p, low) is not None:  # the walls, were the floor the table's level
        return False
    # within WALL_BAND_M of the outline: outside the outline shrunk by it
    near_wall = (~inside_hull(p[:, :2], hull, -WALL_BAND_M)).mean() if hull is not None else 0.0
    _, longest, thinnest = footprint_fill(p)
    return near_wall < WALL_SHARE and not _wall_strip(
        longest, thinnest, float(np.percentile(p[:, 2], 98)), strip_min_length)


def _peeled_objects(part: np.ndarray, pts: np.ndarray, edges: np.ndarray, sub: np.ndarray,
                    hull, band: np.ndarray, floor: float, is_object_sized
                    ) -> list[np.ndarray]:
    """The objects of a part that is mostly wall: an object touching a wall (a can lying
    against it) joins the wall's part, which the wall share then rejects whole. Without the
    points near the outline (the walls' faces and tops project there) the parts left that
    pass _floor_object's tests (no upright strip of any length), with their lower sides, are objects (they stay without their
    sliver near the wall). Seen from above, a lying can shows only its upper half: the floor
    points along its outline, its sides, bring its lowest points down to the floor."""
    keep_pts = np.zeros(len(pts), bool)
    keep_pts[part[inside_hull(pts[part, :2], hull, -PEEL_BAND_M)]] = True
    inner = sub & keep_pts[edges[:, 0]] & keep_pts[edges[:, 1]]
    labels = graph_components(edges[inner], len(pts))
    found = []
    for label in np.unique(labels[keep_pts]):
        piece = _with_sides(np.flatnonzero((labels == label) & keep_pts), band, pts)
        # a strip of any length is what the peel leaves of a wall's inner face seen
        # obliquely (held-out bin 43: 6-8 cm long, 8-9 mm thin, 10 cm high)
        if _floor_object(piece, pts, floor, None, is_object_sized, strip_min_length=0.0):
            found.append(piece)
    return found


def clear_around(rest: np.ndarray, found: list[np.ndarray], pts: np.ndarray,
                 normals: np.ndarray) -> np.ndarray:
    """The container points left to become static geometry: without the sideways-facing ones
    within AROUND_M of a found object's footprint (the object's own bled edge pixels: as
    static walls extended down to the table they would stand inside the object's base);
    the floor around it (facing up) stays."""
    drop = np.zeros(len(rest), bool)
    sideways = np.abs(normals[rest, 2]) < UPRIGHT_NZ
    for part in found:
        try:
            footprint = ConvexHull(pts[part, :2])
        except QhullError:
            continue
        drop |= sideways & inside_hull(pts[rest, :2], footprint, AROUND_M)
    return rest[~drop]
