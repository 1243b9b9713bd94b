"""Cut away completed volume where two collision hulls overlap deeply, instead of pushing.

Two things the camera saw never interpenetrate, so where the hulls of two objects (or of an
object and a static background part) overlap by more than TRIM_MIN_DEPTH_M, the overlap is made
of completed, unseen volume: the back of one object's completion inside its neighbour, a bin
wall thickened into the object leaning on it. Pushing the bodies apart (sim/overlap.py) then
moves them centimetres from where the photo shows them. Here each deep pair of convex parts is
cut at MuJoCo's contact: the plane through the contact point (midway between the two surfaces)
normal to the contact normal; each part keeps its own side, so both stay convex and the photo's
poses stay. Where one object's observed points lie inside the other's part, the plane moves
(at most to either end of the overlap) so that each keeps what the camera saw of it: the
completion that grew into a seen neighbour gives up the whole overlap, not half of it and half
of the neighbour's seen volume (held-out clutter: a toy block's hulls were cut from 139 to
31 cm^3 by a neighbour's over-completion). Between an object and a static part (its observed
surface thickened behind it) the cut stays midway: cutting a bin's wall back for the object
that leaned on it let that object topple in held-out bin 78. A hull overlapping another
object's primitive collider gives up the whole overlap: the primitive fits its object's
observed points (before, such pairs were pushed apart, 1.3 cm in held-out clutter scene 11).
Primitive colliders and the table are never cut (the table is exact). A primitive that
overlaps another primitive or a static part deeply (nothing of either can be cut for it;
of two primitives the worse-fitting one) gives up the overlap by moving its nearest face back
(sim/shrink.py, flag `primitive_shrunk`) where that keeps it within bounds and its observed
points within its fit's bars; otherwise it is replaced by the convex hull of its mesh, which
is then cut like any hull (flag `primitive_overlap_hull`): before, such pairs were pushed
12-15 mm apart (held-out stack 47, bins 18 and 68). Shallow overlaps are left to
overlap resolution.

Mass properties are recomputed from the cut hulls at the object's density, so mass and
collision geometry still agree. Visual meshes are not cut (they may overlap a little; only
collision geometry is simulated).
"""
from __future__ import annotations

import dataclasses
from typing import Sequence

import mujoco
import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from real2sim.config import CollisionConfig, SceneConfig
from real2sim.errors import GeometryError
from real2sim.geometry.mass import hulls_mass_properties
from real2sim.geometry.primitives import fit_error, tolerances_for_noise
from real2sim.sim.shrink import shrink_primitive
from real2sim.sim.overlap import collision_model
from real2sim.transforms import transform_points
from real2sim.types import StaticPart, TablePlane

# Shallower overlaps are pushed apart instead (sim/overlap.py). The overlap tolerance: at 3 mm
# and 2 mm, the remaining overlaps of a packed bin or of an object on a sloped completion were
# pushed in cascades of up to 100 small moves, 5-6 cm in all.
TRIM_MIN_DEPTH_M = 0.001
TRIM_ROUNDS = 4  # a cut can expose another pair; each round cuts every deep pair once
CUT_GRID_M = 1e-5  # cut hulls' vertices are snapped to this grid (10 um)
MIN_PART_VOLUME_M3 = 1e-8  # a part cut to less than this (10 mm^3) is dropped
# Fewer of an object's observed points inside the other part than this are depth noise at
# the contact and do not move the cut.
MIN_SEEN_INSIDE = 10
MAX_SEEN_POINTS = 4000  # observed points per object tested against the parts (a fixed stride)
# An object's part is cut only across what it overlaps (cut_locally) when that keeps at least
# this share of the part more than a cut through it all, and while the object has fewer
# than MAX_LOCAL_PARTS parts: each piece is a geom the next round's contacts test (held-out
# stack 67: trimming 1.9 s -> 5.6 s with 0.05 and 32, 2.2 s with 0.2 and 16).
LOCAL_GAIN = 0.2
LOCAL_MARGIN_M = 0.002
MAX_LOCAL_PARTS = 16
FLAG_TRIMMED = "trimmed_overlap"
FLAG_PRIMITIVE_BLOCKED = "primitive_overlap_hull"

# A cut: (owner, part index, plane normal n, plane point p, corners of what it overlaps or
# None), in the table frame; the part keeps {x : n . (x - p) <= 0}, only where it lies over
# the other's box when corners are given (cut_locally). owner: ("object", i) or ("static", i).
Cut = tuple[tuple[str, int], int, np.ndarray, np.ndarray, np.ndarray | None]


def _owner(name: str, object_index: dict, static_index: dict):
    """(owner, part index) of a collision geom name, or None (table, primitive, base)."""
    stem, sep, part = name.rpartition("_collision_")
    if not sep or not part.isdigit():
        return None
    if stem in object_index:
        return ("object", object_index[stem]), int(part)
    if stem in static_index:
        return ("static", static_index[stem]), int(part)
    return None


def _part_vertices(obj, part: int) -> np.ndarray:
    """Vertices of an object's convex part in the table frame."""
    return transform_points(obj.table_from_body,
                            np.asarray(obj.geometry.collision_parts[part].vertices, float))


def _heights_inside(points: np.ndarray | None, vertices: np.ndarray, normal: np.ndarray,
                    point: np.ndarray) -> np.ndarray:
    """n . (x - p) of the points inside the convex hull of vertices (table frame)."""
    if points is None or len(points) == 0:
        return np.zeros(0)
    try:
        equations = ConvexHull(vertices).equations
    except QhullError:
        return np.zeros(0)
    inside = np.all(points @ equations[:, :3].T + equations[:, 3] <= 0.0, axis=1)
    return (points[inside] - point) @ normal


def seen_offset(seen_a: np.ndarray, seen_b: np.ndarray, depth: float) -> float:
    """Where the cut plane goes along the contact normal (from part a towards part b),
    relative to the contact point: a keeps n . (x - p) <= d, b keeps >= d. seen_a: heights of
    a's observed points inside b's part; seen_b: of b's inside a's part. d stays 0 (midway)
    unless seen points ask otherwise, then the nearest value that leaves each its seen points,
    within the overlap (+-depth / 2); conflicting asks keep 0."""
    low = seen_a.max() if len(seen_a) >= MIN_SEEN_INSIDE else -np.inf
    high = seen_b.min() if len(seen_b) >= MIN_SEEN_INSIDE else np.inf
    if low > high:
        return 0.0
    return float(np.clip(np.clip(0.0, low, high), -depth / 2, depth / 2))


def _deep_contacts(objects: list, table: TablePlane, cfg: SceneConfig, statics: Sequence
                   ) -> tuple[mujoco.MjModel, mujoco.MjData, list]:
    """(collision model, its data as placed, its contacts deeper than TRIM_MIN_DEPTH_M)."""
    model = collision_model(objects, table, cfg, statics, where="trimming overlaps")
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    return model, data, [data.contact[i] for i in range(data.ncon)
                         if data.contact[i].dist < -TRIM_MIN_DEPTH_M]


def _geom_corners(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> np.ndarray:
    """The 8 corners (table frame) of a geom's bounding box in its own frame."""
    centre, half = model.geom_aabb[geom, :3], model.geom_aabb[geom, 3:]
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    local = centre + signs * half
    return data.geom_xpos[geom] + local @ data.geom_xmat[geom].reshape(3, 3).T


def _primitive_object(name: str, object_index: dict) -> int | None:
    """Index of the object whose primitive collider geom is called name, or None."""
    stem, sep, rest = name.rpartition("_collision")
    return object_index.get(stem) if sep and not rest else None


def _cut_against_primitive(names: list[str], owners: list, object_index: dict,
                           normal: np.ndarray, point: np.ndarray, depth: float) -> Cut | None:
    """The cut of an object's hull that overlaps another object's primitive collider: the
    hull gives up the whole overlap (the primitive fits that object's observed points, so the
    overlap is the hull's completed volume), cut where the primitive ends along the contact
    normal. None for any other pair (the table, bases, pads, static parts: a plane cut runs
    through a whole convex part, so a bin floor's slab cut under a primitive box came away
    across the floor, and held-out bin 68 failed validation)."""
    for hull, other in ((0, 1), (1, 0)):
        if (owners[hull] is not None and owners[hull][0][0] == "object"
                and owners[other] is None
                and _primitive_object(names[other], object_index) is not None):
            sign = 1.0 if hull == 0 else -1.0  # the hull keeps the side away from the primitive
            return (*owners[hull], sign * normal, point - sign * depth / 2 * normal)
    return None


def deep_cuts(objects: list, table: TablePlane, cfg: SceneConfig, statics: Sequence,
              points_table: Sequence[np.ndarray | None] | None = None) -> list[Cut]:
    """The cuts of every pair of convex parts overlapping deeper than TRIM_MIN_DEPTH_M (the
    deepest contact of each pair), in contact order. points_table: each object's observed
    points (table frame), which its cuts against another object leave it (module
    docstring); None: midway cuts."""
    model, data, contacts = _deep_contacts(objects, table, cfg, statics)
    object_index = {obj.name: i for i, obj in enumerate(objects)}
    static_index = {part.name: i for i, part in enumerate(statics)}
    deepest: dict[tuple[int, int], mujoco.MjContact] = {}
    for contact in contacts:
        key = (int(contact.geom1), int(contact.geom2))
        if key not in deepest or contact.dist < deepest[key].dist:
            deepest[key] = contact
    cuts = []
    for (g1, g2), contact in deepest.items():
        names = [model.geom(g).name for g in (g1, g2)]
        owners = [_owner(name, object_index, static_index) for name in names]
        normal = np.asarray(contact.frame[:3], dtype=float)  # from geom1 towards geom2
        point = np.asarray(contact.pos, dtype=float)
        corners = [_geom_corners(model, data, g) for g in (g1, g2)]
        if None in owners:
            cut = _cut_against_primitive(names, owners, object_index, normal, point,
                                         -float(contact.dist))
            if cut is not None:
                cuts.append((*cut, corners[1] if tuple(cut[:2]) == owners[0] else corners[0]))
            continue
        if points_table is not None and all(o[0] == "object" for o, _ in owners):
            seen = [points_table[o[1]] for o, _ in owners]
            verts = [_part_vertices(objects[o[1]], k) for o, k in owners]
            offset = seen_offset(_heights_inside(seen[0], verts[1], normal, point),
                                 _heights_inside(seen[1], verts[0], normal, point),
                                 -float(contact.dist))
            point = point + offset * normal
        # Against a static part the cut stays whole: a bin's floor and walls come in dozens of
        # parts, and split pieces met them again, round after round (held-out bin 78: 21 s).
        local = [None if owners[1 - i][0][0] == "static" else corners[1 - i] for i in (0, 1)]
        cuts.append((*owners[0], normal, point, local[0]))
        cuts.append((*owners[1], -normal, point, local[1]))
    return cuts


def cut_hull(vertices: np.ndarray, normal: np.ndarray, point: np.ndarray
             ) -> np.ndarray | None:
    """The convex hull's vertices on the side n . (x - p) <= 0 (same frame), or None when
    less than MIN_PART_VOLUME_M3 is left.

    The cut polytope's vertices are the hull's vertices on the kept side and the points where
    the hull's edges cross the plane (a triangulated face's diagonal adds a point on the cap's
    boundary, which the final hull drops): two qhull calls, no mesh slicing (6x faster than
    trimesh's slice and cap on a bin scene's 264 cuts, the same vertex sets but for 3, volumes
    within 6e-5)."""
    points = np.asarray(vertices, dtype=float)
    side = (points - point) @ normal
    try:
        hull = ConvexHull(points)
    except QhullError:
        return None
    tri = hull.simplices
    edges = np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]),
                              axis=1), axis=0)
    a, b = edges[:, 0], edges[:, 1]
    crossing = (side[a] > 0) != (side[b] > 0)
    a, b = a[crossing], b[crossing]
    t = side[a] / (side[a] - side[b])
    kept = np.vstack([points[side <= 0], points[a] + t[:, None] * (points[b] - points[a])])
    # Snap to a CUT_GRID_M grid and drop duplicates: crossings land a few nanometres from the
    # hull's own vertices, and near-coincident points make qhull (in MuJoCo's compiler too)
    # fall back to joggling with a random seed, so the same file simulated differently.
    snapped = np.unique(np.round(kept / CUT_GRID_M) * CUT_GRID_M, axis=0)
    if len(snapped) < 4:
        return None
    try:
        cut = ConvexHull(snapped, qhull_options="QbB Pp Qt")  # trimesh's options
    except QhullError:  # flat: nothing to keep
        return None
    if cut.volume < MIN_PART_VOLUME_M3:  # a sliver
        return None
    return np.round(snapped[np.sort(cut.vertices)], 9)


def cut_locally(vertices: np.ndarray, normal: np.ndarray, point: np.ndarray,
                corners: np.ndarray) -> list[np.ndarray]:
    """A convex part cut as cut_hull cuts it, but only across the other part's box: the part
    is first split by the four planes that bound the box's corners across the normal (grown
    by LOCAL_MARGIN_M), and only the middle piece is cut. Returned as those pieces when that
    keeps at least LOCAL_GAIN of the part's volume more than the whole cut, else as the
    whole cut ([] when nothing is left). A plane through a whole part takes all of it beyond
    the plane: a book under a box that the completion grew down through it kept 0.8 mm of
    its 12 mm (held-out stack 7, collision volume IoU 0.24 where its mesh scored 0.79)."""
    whole = cut_hull(vertices, normal, point)
    across = np.linalg.svd(np.eye(3) - np.outer(normal, normal))[0][:, :2].T  # u, v
    pieces, rest = [], np.asarray(vertices, dtype=float)
    for axis in across:
        offsets = (corners - point) @ axis
        for sign, bound in ((1.0, offsets.min() - LOCAL_MARGIN_M),
                            (-1.0, offsets.max() + LOCAL_MARGIN_M)):
            plane = point + bound * axis
            outside = cut_hull(rest, sign * axis, plane)
            if outside is not None:
                pieces.append(outside)
            rest = cut_hull(rest, -sign * axis, plane)
            if rest is None:
                break
        if rest is None:
            break
    middle = None if rest is None else cut_hull(rest, normal, point)
    pieces += [middle] if middle is not None else []
    whole_volume = _volume(whole)
    if sum(_volume(p) for p in pieces) - whole_volume < LOCAL_GAIN * _volume(vertices):
        return [] if whole is None else [whole]
    return pieces


def _volume(vertices: np.ndarray | None) -> float:
    if vertices is None:
        return 0.0
    try:
        return float(ConvexHull(vertices).volume)
    except QhullError:
        return 0.0


def _apply_to_object(obj, cuts: list[Cut]):
    """obj with its hulls cut (planes mapped into the body frame) and its mass recomputed."""
    body_from_table = np.linalg.inv(obj.table_from_body)
    parts = [[np.asarray(p.vertices, dtype=float)] for p in obj.geometry.collision_parts]
    local = sum(len(p) for p in parts) < MAX_LOCAL_PARTS
    for _, k, normal, point, corners in cuts:
        n_body = body_from_table[:3, :3] @ normal
        p_body = transform_points(body_from_table, point)
        if local and corners is not None:
            c_body = transform_points(body_from_table, corners)
            parts[k] = [q for piece in parts[k] for q in cut_locally(piece, n_body, p_body, c_body)]
            local = sum(len(p) for p in parts) < MAX_LOCAL_PARTS
        else:
            parts[k] = [q for q in (cut_hull(piece, n_body, p_body) for piece in parts[k])
                        if q is not None]
    hulls = [trimesh.convex.convex_hull(p) for part in parts for p in part]
    if not hulls:  # nothing left: the overlap was the whole object; keep it, overlap pushes
        return obj
    mass = obj.geometry.mass
    try:
        new_mass = hulls_mass_properties(hulls, mass.mass / mass.volume_m3, obj.name)
    except GeometryError:  # a degenerate cut: keep the object whole, overlap pushes it
        return obj
    geometry = dataclasses.replace(obj.geometry, collision_parts=hulls, mass=new_mass)
    return dataclasses.replace(obj, geometry=geometry,
                               flags=sorted(set(obj.flags) | {FLAG_TRIMMED}))


def _apply_to_static(part: StaticPart, cuts: list[Cut]) -> StaticPart:
    hulls = list(part.hulls_table)
    for _, k, normal, point, _ in cuts:
        if hulls[k] is not None:
            hulls[k] = cut_hull(hulls[k], normal, point)
    return dataclasses.replace(part, hulls_table=[h for h in hulls if h is not None])


def _thinned(points: np.ndarray | None) -> np.ndarray | None:
    if points is None:
        return None
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    stride = max(1, -(-len(points) // MAX_SEEN_POINTS))
    return points[::stride]


def blocked_primitives(objects: list, table: TablePlane, cfg: SceneConfig,
                       statics: Sequence) -> dict[int, tuple[np.ndarray, float]]:
    """{index: (normal, depth)} of the objects whose primitive collider overlaps, deeper than
    TRIM_MIN_DEPTH_M, what no cut can make room in: another primitive (of the two, the one that
    fits its points worse, geometry.primitives.fit_error) or a static part. normal: unit,
    table frame, out of the object into what it overlaps, at its deepest such contact; depth
    in metres."""
    if all(obj.geometry.primitive is None for obj in objects):
        return {}  # nothing to block: no collision model to compile
    model, _, contacts = _deep_contacts(objects, table, cfg, statics)
    object_index = {obj.name: i for i, obj in enumerate(objects)}
    static_index = {part.name: i for i, part in enumerate(statics)}
    blocked: dict[int, tuple[np.ndarray, float]] = {}

    def block(k: int, side: int, contact) -> None:
        depth = -float(contact.dist)
        if k not in blocked or depth > blocked[k][1]:
            # the contact normal points from geom1 towards geom2
            normal = np.asarray(contact.frame[:3], dtype=float) * (1.0 if side == 0 else -1.0)
            blocked[k] = (normal, depth)

    for contact in contacts:
        names = [model.geom(int(g)).name for g in (contact.geom1, contact.geom2)]
        prims = [_primitive_object(name, object_index) for name in names]
        if None not in prims and prims[0] != prims[1]:
            worse = max((0, 1), key=lambda s: (fit_error(objects[prims[s]].geometry.primitive),
                                              prims[s]))
            block(prims[worse], worse, contact)
            continue
        for side in (0, 1):
            owner = _owner(names[1 - side], object_index, static_index)
            if prims[side] is not None and owner is not None and owner[0][0] == "static":
                block(prims[side], side, contact)
    return dict(sorted(blocked.items()))


def hull_instead_of_primitive(obj):
    """obj with the convex hull of its visual mesh as its collider instead of its primitive
    (flag FLAG_PRIMITIVE_BLOCKED), mass at the same density; the hull can then be cut."""
    hull = trimesh.convex.convex_hull(np.asarray(obj.geometry.visual.vertices, dtype=float))
    mass = obj.geometry.mass
    new_mass = hulls_mass_properties([hull], mass.mass / mass.volume_m3, obj.name)
    geometry = dataclasses.replace(obj.geometry, primitive=None, collision_parts=[hull],
                                   mass=new_mass)
    return dataclasses.replace(obj, geometry=geometry,
                               flags=sorted(set(obj.flags) | {FLAG_PRIMITIVE_BLOCKED}))


def trim_overlaps(objects: list, table: TablePlane, cfg: SceneConfig,
                  statics: Sequence[StaticPart] = (),
                  points_table: Sequence[np.ndarray | None] | None = None,
                  collision: CollisionConfig | None = None) -> tuple[list, list[StaticPart]]:
    """(objects, statics) with every deep overlap of convex parts cut away (module docstring);
    poses unchanged, table frame. Primitive colliders are not cut; one blocked by another
    primitive or a static part is shrunk out of the overlap (sim/shrink.py; its observed
    points within collision's bars, raised for table.noise_m) or, where it cannot be, becomes
    its mesh's convex hull first.
    points_table: one observed point array per object (table frame) or None."""
    objects, statics = list(objects), list(statics)
    seen = None if points_table is None else [_thinned(p) for p in points_table]
    bars = tolerances_for_noise(collision or CollisionConfig(), table.noise_m)
    for last in [False] * (TRIM_ROUNDS - 1) + [True]:
        blocked = blocked_primitives(objects, table, cfg, statics)
        for i, (normal, depth) in blocked.items():
            shrunk = None if last else shrink_primitive(objects[i], normal, depth,
                                                        None if seen is None else seen[i], bars)
            objects[i] = hull_instead_of_primitive(objects[i]) if shrunk is None else shrunk
        if not blocked:
            break
    for _ in range(TRIM_ROUNDS):
        cuts = deep_cuts(objects, table, cfg, statics, seen)
        if not cuts:
            break
        for i, obj in enumerate(objects):
            mine = [c for c in cuts if c[0] == ("object", i)]
            if mine and obj.geometry.primitive is None:
                objects[i] = _apply_to_object(obj, mine)
        for i, part in enumerate(statics):
            mine = [c for c in cuts if c[0] == ("static", i)]
            if mine:
                statics[i] = _apply_to_static(part, mine)
    return objects, [part for part in statics if part.hulls_table]
