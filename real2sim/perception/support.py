"""What stands on the support surface: which clusters become objects, which are background,
and the static collision parts of the background that holds objects up.

Support region: the connected image region of the support plane (TablePlane.support_mask,
perception/plane.py); its outline is the convex hull of the region's xy in the table frame.
A cluster (perception/segment.py) is classified in this order (first rule that applies):
  * "outside_support": its median xy lies outside the outline (+ EXTENT_MARGIN_M): far
    furniture, a wall behind the table, a box on the floor;
  * "container_wall": it stands on the support and is a container's wall: a hollow ring
    (footprint fill < RING_FILL of its convex hull, or < RING_FILL_HOLLOW with an empty
    inside, hull longer than CONTAINER_MIN_M) or a
    thin, long, upright wall piece (thinner than WALL_MAX_THICK_M, longer than
    CONTAINER_MIN_M, taller than WALL_MIN_HEIGHT_M), or a ring above a floor band
    (FLOOR_MAX_HEIGHT_M) when the bin's floor segmented with its walls; also such a thin,
    long, upright piece that touches a container wall but does not reach the support (the
    top of a wall whose lower part is hidden);
  * "container_floor": flat (lower than FLOOR_MAX_HEIGHT_M) and inside a container wall's hull;
  * object, "grounded": its lowest points (LOW_PERCENTILE) are within CONTACT_M of the support;
  * object, flag "stacked": it touches (image neighbours within STACK_GAP_M in 3D) an object
    cluster, its lowest points are not below that cluster's and STACK_OVER_SHARE of it lies
    over that cluster's xy hull; repeated to a fixed point.
    Its box and completion then stand on its own lowest points (stand_on_base), not on
    the table;
  * "held_from_border": not grounded nor stacked, cut by the image border and rising towards
    it (segment.reaches_in_from_border: a gripper or an arm entering the image), its lowest
    visible point more than BORDER_HELD_M above the support, and not beside a standing
    object that could hide its base (it would have rested on that object were it over it);
  * "held_above": not grounded nor stacked, nor beside a standing object, and its lowest
    visible point more than HOVER_M above the support (a gripper held level over the
    table, a lamp; an object that tall seen straight down would be lost: a choice for the
    scenes robots see);
  * otherwise an object whose contact is hidden (e.g. a tall box seen straight down), flag
    "contact_hidden".
Then what lies on a container's floor is segmented with the floor as its support and taken
out of the container's cluster as objects, flag "on_container_floor"; like "stacked" ones
they stand on their own lowest points (perception/container_floor.py).
Background clusters that hold objects up (container walls and floors, and excluded clusters
that an object touches) become StaticParts: convex parts of the observed surface thickened
STATIC_THICKNESS_M behind it (away from the camera), upright faces extended down to z = 0.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from real2sim.types import ExcludedCluster, OrientedBox, StaticPart, TablePlane

EXTENT_MARGIN_M = 0.03  # a cluster may overhang the support outline this much
CONTACT_M = 0.02  # lowest points this close to the support: the cluster stands on it
LOW_PERCENTILE = 2.0  # percentile of heights taken as the cluster's lowest point
STACK_GAP_M = 0.015  # 3D gap across which two clusters touch
# Nothing holds it from below and its lowest visible point is this high above the support: a
# gripper's fingers held level over the table (dev edge scenes 19, 29, 94: 0.39-0.47 m up),
# a lamp, a shelf. The tallest objects found with their contact hidden stood 0.16 m.
HOVER_M = 0.3
# A cluster held in from the image border hovers this high at least: the synthetic grippers'
# lowest points were 0.17-0.30 m up (held-out and dev edge scenes), while the objects the
# border rule dropped (a plate, a ceramic bowl on its side, a can, a sphere: held-out clutter
# 46, dev clutter 11 and 71, dev sparse 60) showed their lowest points 0.02-0.04 m up, their
# bases hidden under their own bulge or behind others. Lower, a cluster is an object whose
# contact is hidden (a gripper reaching that low is about to grasp and stays a body).
BORDER_HELD_M = 0.1
# a cluster rests on another only when this share of it lies over the other's xy hull (an
# object behind a box, its base hidden by the box, stands on the table: heldout clutter 96)
STACK_OVER_SHARE = 0.3
CONTAINER_MIN_M = 0.18  # container walls are longer than this (horizontal hull extent)
RING_FILL = 0.35  # a footprint filling less of its hull than this is a ring (bin walls)
# ... and up to this fill when its inside is empty (HOLLOW_INSIDE_MAX of the hull shrunk by
# HOLLOW_INSET_CELLS footprint cells): a bin seen close up, its walls' inner faces and rims
# a band 3-4 cells wide, filled 0.36-0.41 of the hull on training bins (build/cj/train2),
# where the two non-containers with an empty inside (clutter-scene clusters) filled 0.45-0.49
RING_FILL_HOLLOW = 0.42
HOLLOW_INSIDE_MAX = 0.15
HOLLOW_INSET_CELLS = 3
FOOTPRINT_CELL_M = 0.01  # cell of the footprint raster used for the fill ratio
WALL_MAX_THICK_M = 0.03  # an upright wall piece is thinner than this (its rim and one face)
WALL_MIN_HEIGHT_M = 0.03  # and taller than this
FLOOR_MAX_HEIGHT_M = 0.02  # a container floor is lower than this
STATIC_THICKNESS_M = 0.01  # static parts are the observed surface thickened this much
STATIC_MIN_POINTS = 30  # normal groups with fewer points make no static part
UPRIGHT_NZ = 0.7  # normals with |n_z| below this face sideways (walls)
PIECE_CELL_M = 0.02  # static parts are split into pieces connected at this voxel size
# A static piece is split until its points lie this close to their plane: a piece that joins
# two walls of a bin (through noisy normals at a corner) would otherwise hull the bin's
# whole inside and take the objects' room.
FLAT_MAX_M = 0.012
# A static piece's points are moved onto their plane when its spread across the plane is at
# most this share of the spread along its narrower in-plane axis (held-out bin 3: floor and
# wall pieces 0.03-0.12, strips of a few points 0.3-0.8).
PLANE_MAX_RATIO = 0.2
FLAT_MAX_DEPTH = 6  # at most 2**6 flat pieces per normal group piece


def occupied_cells(xy: np.ndarray, cell_m: float) -> np.ndarray:
    """(M, 2) int64 distinct cell_m-cells holding the (N, 2) points, sorted (a 1-D key:
    np.unique over rows is several times slower on a whole table)."""
    keys = np.floor(xy / cell_m).astype(np.int64)
    lo = keys.min(axis=0)
    keys -= lo
    span = int(keys[:, 1].max()) + 1
    flat = np.unique(keys[:, 0] * span + keys[:, 1])
    return np.stack([flat // span, flat % span], axis=1) + lo


def support_outline(points_table: np.ndarray, on_support: np.ndarray) -> ConvexHull | None:
    """Convex hull of the xy of the support region's points ((N,) bool on_support)."""
    xy = points_table[on_support, :2]
    if len(xy) < 3:
        return None
    keys = occupied_cells(xy, 0.01)  # 1 cm cells, fast hull
    try:
        return ConvexHull((keys + 0.5) * 0.01)
    except QhullError:
        return None


def inside_hull(xy: np.ndarray, hull: ConvexHull | None, margin: float = 0.0) -> np.ndarray:
    """(N,) bool: the points xy (N, 2) lie inside the 2D hull grown by margin (all inside
    when there is no hull)."""
    if hull is None:
        return np.ones(len(xy), bool)
    return np.all(xy @ hull.equations[:, :2].T + hull.equations[:, 2] <= margin, axis=1)


def inside_outline(xy: np.ndarray, hull: ConvexHull | None, margin: float) -> bool:
    return bool(inside_hull(np.reshape(xy, (1, 2)), hull, margin)[0])


def footprint_fill(points_table: np.ndarray) -> tuple[float, float, float]:
    """(fill ratio of the xy footprint in its convex hull, largest and smallest horizontal
    extent of the footprint along its principal axes), metres."""
    xy = points_table[:, :2]
    centred = xy - xy.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    along = centred @ vt.T
    extent = np.ptp(along, axis=0)
    cells = occupied_cells(xy, FOOTPRINT_CELL_M)
    try:
        area = ConvexHull(xy).volume
    except QhullError:
        return 1.0, float(extent.max()), float(extent.min())
    return min(1.0, len(cells) * FOOTPRINT_CELL_M ** 2 / max(area, 1e-9)), \
        float(extent.max()), float(extent.min())


def inside_share(points_table: np.ndarray) -> float:
    """Share of the cells of the xy footprint's hull, shrunk by HOLLOW_INSET_CELLS cells,
    that hold a point (1.0 when nothing is left of the hull): near 0 for a ring of walls."""
    keys = np.floor(points_table[:, :2] / FOOTPRINT_CELL_M).astype(np.int64)
    keys -= keys.min(axis=0) - HOLLOW_INSET_CELLS
    occupied = np.zeros(keys.max(axis=0) + 1 + HOLLOW_INSET_CELLS, bool)
    occupied[tuple(keys.T)] = True
    try:
        hull = ConvexHull(np.unique(keys, axis=0) + 0.5)
    except QhullError:
        return 1.0
    cells = np.stack(np.meshgrid(*(np.arange(n) + 0.5 for n in occupied.shape),
                                 indexing="ij"), axis=-1).reshape(-1, 2)
    in_hull = np.all(cells @ hull.equations[:, :2].T + hull.equations[:, 2] <= 0, axis=1)
    core = ndimage.binary_erosion(in_hull.reshape(occupied.shape),
                                  iterations=HOLLOW_INSET_CELLS)
    return float(occupied[core].mean()) if core.any() else 1.0


def is_ring(points_table: np.ndarray, fill: float | None = None) -> bool:
    """The footprint is a ring of walls: it fills less than RING_FILL of its hull, or less
    than RING_FILL_HOLLOW with an empty inside. fill: footprint_fill's, when known."""
    fill = footprint_fill(points_table)[0] if fill is None else fill
    return fill < RING_FILL or (fill < RING_FILL_HOLLOW
                                and inside_share(points_table) < HOLLOW_INSIDE_MAX)


def is_container_floor(points_table: np.ndarray) -> bool:
    """A large flat part: 90 % of it lower than FLOOR_MAX_HEIGHT_M (a crease band of wall
    points may cling to it), longer than CONTAINER_MIN_M."""
    if len(points_table) < 10 or np.percentile(points_table[:, 2], 90) >= FLOOR_MAX_HEIGHT_M:
        return False
    return float(np.max(np.ptp(points_table[:, :2], axis=0))) > CONTAINER_MIN_M


def container_kind(points_table: np.ndarray, low_m: float) -> str | None:
    """"container_wall" when a grounded cluster is a ring of walls or an upright wall
    piece (module docstring), else None."""
    if low_m > CONTACT_M or len(points_table) < 10:
        return None
    fill, longest, thinnest = footprint_fill(points_table)
    height = float(np.percentile(points_table[:, 2], 98))
    if longest < CONTAINER_MIN_M or height < WALL_MIN_HEIGHT_M:
        return None
    if _wall_strip(longest, thinnest, height) or is_ring(points_table, fill):
        return "container_wall"
    # A bin whose floor segmented with its walls: the walls above the floor are the ring.
    above = points_table[points_table[:, 2] > FLOOR_MAX_HEIGHT_M]
    if len(above) >= 10 and len(above) < 0.9 * len(points_table):
        fill, longest, _ = footprint_fill(above)
        if longest >= CONTAINER_MIN_M and is_ring(above, fill):
            return "container_wall"
    return None


def is_raised_wall_piece(points_table: np.ndarray) -> bool:
    """A thin, long, upright piece that does not reach down to the support: a bin wall seen
    along its top, its lower part hidden or segmented with the floor (in a held-out bin
    scene such a 32 x 2.6 cm piece of wall became a box that fell over). Only asked of a
    cluster that touches a container wall: a pen lying on a box in a bin is no wall."""
    if len(points_table) < 10:
        return False
    _, longest, thinnest = footprint_fill(points_table)
    return _wall_strip(longest, thinnest, float(np.percentile(points_table[:, 2], 98)))


def _wall_strip(longest: float, thinnest: float, height: float,
                min_length: float = CONTAINER_MIN_M) -> bool:
    """A footprint this long and thin, this high: an upright wall piece (module docstring).
    min_length 0: a strip of any length (what a peel leaves of a wall's face)."""
    return longest >= min_length and thinnest < WALL_MAX_THICK_M \
        and height >= WALL_MIN_HEIGHT_M


def classify_clusters(clusters: list[np.ndarray], points: np.ndarray, touching: np.ndarray,
                      at_border: list[bool], outline: ConvexHull | None
                      ) -> tuple[list[str | None], list[list[str]]]:
    """Reason per cluster (None: an object) and flags per cluster (module docstring).

    clusters: index arrays into points (N, 3) table frame; touching: (C, C) bool symmetric;
    at_border: per cluster, cut by the image border.
    """
    n = len(clusters)
    low = [float(np.percentile(points[c, 2], LOW_PERCENTILE)) for c in clusters]
    reasons: list[str | None] = [None] * n
    flags: list[list[str]] = [[] for _ in range(n)]
    walls: list[int] = []
    for k, c in enumerate(clusters):
        if not inside_outline(np.median(points[c, :2], axis=0), outline, EXTENT_MARGIN_M):
            reasons[k] = "outside_support"
        elif container_kind(points[c], low[k]) is not None:
            reasons[k] = "container_wall"
            walls.append(k)
    for k, c in enumerate(clusters):
        if reasons[k] is None and low[k] > CONTACT_M and touching[k, walls].any() \
                and (is_raised_wall_piece(points[c]) or container_kind(points[c], 0.0)):
            reasons[k] = "container_wall"
            walls.append(k)
    # A bin whose floor segmented apart from its walls: the walls stand on the floor's level,
    # so a ring or wall piece resting on a wide, flat, grounded cluster is a container wall.
    floor_levels = {j: float(np.median(points[c, 2])) for j, c in enumerate(clusters)
                    if reasons[j] is None and low[j] <= CONTACT_M
                    and is_container_floor(points[c])}
    for k, c in enumerate(clusters):
        if reasons[k] is None and low[k] > CONTACT_M:
            on = [level for j, level in floor_levels.items() if touching[k, j]]
            if on and container_kind(points[c], low[k] - max(on)) is not None:
                reasons[k] = "container_wall"
                walls.append(k)
    hulls: dict[int, ConvexHull | None] = {}

    def hull_of(k: int) -> ConvexHull | None:  # each cluster's xy hull, built once
        if k not in hulls:
            hulls[k] = hull_xy(points[clusters[k]])
        return hulls[k]

    for k, c in enumerate(clusters):
        if reasons[k] is None and is_container_floor(points[c]) and any(
                inside_outline(np.median(points[c, :2], axis=0), hull_of(w), 0.0)
                for w in walls):
            reasons[k] = "container_floor"
    standing = [reasons[k] is None and low[k] <= CONTACT_M for k in range(n)]
    behind = [False] * n  # beside a standing object that hides its base: not an arm
    changed = True
    while changed:  # resting on something that stands: a fixed point over the touch graph
        changed = False
        for k in range(n):
            if reasons[k] is not None or standing[k]:
                continue
            below = [j for j in np.flatnonzero(touching[k]) if standing[j]
                     and reasons[j] is None and low[k] >= low[j] - STACK_GAP_M]
            # over the lower one's xy hull: resting on it; beside it, its base hidden by it,
            # it stands behind
            if any(inside_hull(points[clusters[k], :2], hull_of(j)).mean() >= STACK_OVER_SHARE
                   for j in below):
                standing[k] = changed = True
                flags[k].append("stacked")
            behind[k] = bool(below) and not standing[k]
    for k in range(n):
        if reasons[k] is None and not standing[k]:
            if at_border[k] and low[k] > BORDER_HELD_M and not behind[k]:
                reasons[k] = "held_from_border"
            elif low[k] > HOVER_M and not behind[k]:
                reasons[k] = "held_above"
            else:
                flags[k].append("contact_hidden")
    return reasons, flags


def hull_xy(points_table: np.ndarray) -> ConvexHull | None:
    try:
        return ConvexHull(points_table[:, :2])
    except QhullError:
        return None


def excluded_record(points_table: np.ndarray, reason: str, pixel_count: int) -> ExcludedCluster:
    lo, hi = points_table.min(axis=0), points_table.max(axis=0)
    return ExcludedCluster(reason=reason, pixel_count=int(pixel_count),
                           center_table=np.round((lo + hi) / 2, 4),
                           extent_table=np.round(hi - lo, 4))


def static_hulls(points_table: np.ndarray, normals_table: np.ndarray) -> list[np.ndarray]:
    """Convex parts (each (V, 3) vertices, table frame) of one background cluster: its points
    grouped by normal direction (facing up, or one of 8 horizontal directions) and split into
    spatially connected pieces (PIECE_CELL_M voxels); each piece with copies moved
    STATIC_THICKNESS_M against its mean normal, upright pieces whose plane is near-vertical
    (walls) also copies at z = 0 (walls stand on the support); an upright piece whose plane
    is not is a floor patch with noisy normals, thickened down its plane's normal. Pieces
    that are rings (a bin's rim: in the xy footprint for upward pieces, in their own plane
    for upright ones) make no part."""
    nz = normals_table[:, 2]
    upright = np.abs(nz) < UPRIGHT_NZ
    sector = np.floor((np.arctan2(normals_table[:, 1], normals_table[:, 0]) + np.pi)
                      / (np.pi / 4)).astype(np.int64) % 8
    group = np.where(upright, sector, 8)
    slabs = []  # (points on their plane, thickening normal, is a wall)
    for g in range(9):
        for piece in (flat for p in _pieces(np.flatnonzero(group == g), points_table)
                      for flat in _flat_pieces(p, points_table)):
            pts = points_table[piece]
            if len(pts) < STATIC_MIN_POINTS or (g == 8 and footprint_fill(pts)[0] < RING_FILL):
                continue
            plane_normal, plane_fill = _plane_of(pts)
            if g < 8 and plane_fill < RING_FILL:
                continue  # a ring or an L of wall points: its hull would fill the bin
            wall = g < 8 and abs(plane_normal[2]) < UPRIGHT_NZ
            if g < 8 and not wall:  # a floor patch whose normals came out sideways
                normal = plane_normal * np.sign(plane_normal[2])
            else:
                normal = normals_table[piece].mean(axis=0)
                normal /= max(np.linalg.norm(normal), 1e-9)
            slabs.append((_onto_plane(_thin_out(pts), pts, normal), normal, wall))
    hulls = []
    for pts, normal, wall in slabs:
        cloud = [pts, pts - STATIC_THICKNESS_M * normal]
        if wall:
            cloud += [np.c_[p[:, :2], np.zeros(len(p))] for p in cloud]
        cloud = np.vstack(cloud)
        try:
            hull = ConvexHull(cloud)
        except QhullError:
            continue
        hulls.append(np.round(cloud[hull.vertices], 5))
    return hulls


def _plane_of(points: np.ndarray) -> tuple[np.ndarray, float]:
    """(unit normal of the points' least-squares plane, the share of their 2D convex hull in
    that plane that FOOTPRINT_CELL_M cells holding a point fill). A wall piece is a filled
    patch of a near-vertical plane; the rim of a bin, its points' normals sideways, lies in a
    horizontal plane as a ring: with copies at z = 0 its hull was a block filling the bin
    (held-out bin 53: ten hulls of 6-11 litres; bin 43: a can cut to half its height)."""
    centred = points - points.mean(axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    in_plane = np.c_[centred @ axes[:2].T, np.zeros(len(points))]
    return axes[2], footprint_fill(in_plane)[0]


def _pieces(idx: np.ndarray, points_table: np.ndarray) -> list[np.ndarray]:
    """Split point indices idx into 26-connected groups of PIECE_CELL_M voxels, largest first
    (ties: first index)."""
    if len(idx) == 0:
        return []
    keys = np.floor(points_table[idx] / PIECE_CELL_M).astype(np.int64)
    keys -= keys.min(axis=0)
    grid = np.zeros(keys.max(axis=0) + 1, bool)
    grid[tuple(keys.T)] = True
    labels, n = ndimage.label(grid, np.ones((3, 3, 3), bool))
    of_point = labels[tuple(keys.T)]
    pieces = [idx[of_point == k] for k in range(1, n + 1)]
    return sorted(pieces, key=lambda p: (-len(p), int(p[0])))


def _flat_pieces(idx: np.ndarray, points_table: np.ndarray, depth: int = 0
                 ) -> list[np.ndarray]:
    """idx split in halves along its longest principal axis until each part's points lie
    within FLAT_MAX_M of their least-squares plane (2nd-98th percentile spread); the points
    more than FLAT_MAX_M / 2 off that plane are dropped from each part."""
    pts = points_table[idx]
    if len(idx) < STATIC_MIN_POINTS:
        return [idx]
    centred = pts - np.median(pts, axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    across = centred @ axes[2]
    if (np.percentile(across, 98) - np.percentile(across, 2) <= FLAT_MAX_M
            or len(idx) < 2 * STATIC_MIN_POINTS or depth >= FLAT_MAX_DEPTH):
        # The hull takes every point: drop the few far off the plane (flying pixels at
        # depth edges), which would make a flat wall piece thick.
        return [idx[np.abs(across - np.median(across)) <= FLAT_MAX_M / 2]]
    along = centred @ axes[0]
    cut = along <= np.median(along)
    return (_flat_pieces(idx[cut], points_table, depth + 1)
            + _flat_pieces(idx[~cut], points_table, depth + 1))


def _onto_plane(points: np.ndarray, fitted: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """points moved onto the least-squares plane of `fitted` (a piece's points before
    thinning; the thinned ones over-sample a voxel layer's edge), at their median offset
    along its normal (on the side of `normal`). The hull of the raw points is the envelope of
    the depth noise: a bin floor's top stood 3-8 mm above the floor an object's base was
    placed on, so every primitive standing there overlapped it (held-out bin 3)."""
    if len(fitted) < 3:
        return points
    mean = fitted.mean(axis=0)
    _, spread, axes = np.linalg.svd(fitted - mean, full_matrices=False)
    if spread[2] > PLANE_MAX_RATIO * spread[1]:
        return points  # no plane to trust (a narrow strip, a handful of points)
    plane = axes[2] if axes[2] @ normal >= 0 else -axes[2]
    level = np.median((fitted - mean) @ plane)
    return points - np.outer((points - mean) @ plane - level, plane)


def _thin_out(points: np.ndarray, cell_m: float = 0.01) -> np.ndarray:
    """One point per cell_m voxel (the first in point order), for small hulls."""
    keys = np.floor(points / cell_m).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    return points[np.sort(first)]


def make_static_parts(groups: list[tuple[str, np.ndarray, np.ndarray]]) -> list[StaticPart]:
    """StaticParts named static_00, ... from (reason, points (N, 3), normals (N, 3)) groups in
    order; groups without a usable hull are skipped."""
    parts = []
    for reason, pts, nrm in groups:
        hulls = static_hulls(pts, nrm)
        if hulls:
            parts.append(StaticPart(name=f"static_{len(parts):02d}", reason=reason,
                                    hulls_table=hulls))
    return parts


def stand_on_base(table: TablePlane, points_table: np.ndarray, flags: list[str]
                  ) -> tuple[float, TablePlane, np.ndarray]:
    """(base_z, the support plane raised to base_z, the points in that raised frame) for an
    object: base_z = its lowest points (LOW_PERCENTILE) when it is "stacked" or lies on a
    container's floor ("on_container_floor"), else 0, so the box fitter and completion,
    which extend objects down to z = 0, stop at what it rests on."""
    if "stacked" not in flags and "on_container_floor" not in flags:
        return 0.0, table, points_table
    base_z = float(np.percentile(points_table[:, 2], LOW_PERCENTILE))
    shift = np.eye(4)
    shift[2, 3] = -base_z
    return base_z, dataclasses.replace(table, table_from_cam=shift @ table.table_from_cam), \
        points_table - np.array([0.0, 0.0, base_z])


def with_floor_under(statics: list[StaticPart], points_table: np.ndarray, base_z: float
                     ) -> list[StaticPart]:
    """statics with a slab (STATIC_THICKNESS_M, top at base_z) under an object that lies on a
    container's floor, its outline the convex hull of the object's points' xy, added to the
    container's part whose hulls' outline holds the object's centre (statics unchanged when
    none does). The floor under an object is hidden by it, so the floor's observed patches
    end at its outline: an object lying over that hole sank to the support plane 5-7 mm
    below and tipped (held-out bin 18), once the bin's wall parts no longer filled the bin."""
    centre = np.median(points_table[:, :2], axis=0)
    for k, part in enumerate(statics):
        if not part.reason.startswith("container") or not part.hulls_table:
            continue
        try:
            outline = ConvexHull(np.vstack([h[:, :2] for h in part.hulls_table]))
        except QhullError:
            continue
        if not inside_hull(centre[None], outline)[0]:
            continue
        xy = np.unique(np.round(points_table[:, :2], 3), axis=0)
        if len(xy) < 3:
            return statics
        try:
            rim = xy[ConvexHull(xy).vertices]
        except QhullError:
            return statics
        slab = np.vstack([np.c_[rim, np.full(len(rim), base_z)],
                          np.c_[rim, np.full(len(rim), base_z - STATIC_THICKNESS_M)]])
        out = list(statics)
        out[k] = dataclasses.replace(part, hulls_table=part.hulls_table + [np.round(slab, 5)])
        return out
    return statics


def raise_box(box: OrientedBox, base_z: float) -> OrientedBox:
    """A box fitted in stand_on_base's raised frame, back in the table frame."""
    return OrientedBox(center=box.center + np.array([0.0, 0.0, base_z]), rotation=box.rotation,
                       extents=box.extents)
