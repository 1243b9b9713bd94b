"""What holds each object up, and a contact base where it stands on the table.

Footprint base (add_footprint_bases): an object standing on the table touches it where the photo
shows its lowest observed points, but its completed bottom is often a bulge it would rock on.
Each such object gets a thin convex prism (BASE_THICKNESS_M, collision only, no mass) whose
bottom lies at the object's lowest collision point and whose outline is the 2D convex hull of
its collision vertices near that bottom plus its observed points near the table (the observed
footprint). An object photographed standing is statically stable, so when its centre of mass
projects outside that outline (a completed base narrower than the real one) the outline is
widened by a disc of COM_MARGIN_M around the projection (flag `footprint_extended`).

Support graph (infer_supports): after placement, one mj_collision with every geom's margin
raised to CONTACT_GAP_M lists what touches what. An object whose lowest point is within
TABLE_GAP_M of the table stands on it; a contact whose normal is mostly vertical
(|n_z| >= VERTICAL_NORMAL_Z) with the other body below is a support; a mostly horizontal one
is leaning (the object leans on a neighbour or a static part: bin walls, a wall, given as
`statics`, named by their part). Recorded in scene.json.
"""
from __future__ import annotations

import dataclasses
from typing import Sequence

import mujoco
import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from real2sim.config import SceneConfig
from real2sim.sim.scene import SceneObject
from real2sim.sim.overlap import collision_model
from real2sim.transforms import transform_points
from real2sim.types import TablePlane

BASE_THICKNESS_M = 0.002  # the prism's height
MIN_OUTLINE_WIDTH_M = 0.001  # a footprint or pad outline narrower than this is none
BOTTOM_BAND_M = 0.004  # collision vertices this close to the lowest one belong to the bottom
OBSERVED_BAND_M = 0.015  # observed points this close to the table show the footprint
ON_TABLE_MAX_M = 0.01  # an object whose lowest collision point is below this stands on the table
COM_MARGIN_M = 0.005  # radius of the disc added around an outside centre of mass
FLAG_FOOTPRINT_EXTENDED = "footprint_extended"
CONTACT_GAP_M = 0.003  # bodies closer than this touch
TABLE_GAP_M = 0.003  # an object this close to the table top rests on it
VERTICAL_NORMAL_Z = 0.7  # as sim/overlap.py: |n_z| above this is resting on, below it leaning


def convex_outline(points_xy: np.ndarray) -> np.ndarray | None:
    """(P, 2) convex hull vertices of 2D points, or None when they span no area (a hull
    narrower than MIN_OUTLINE_WIDTH_M: its prism is a sheet MuJoCo cannot hull)."""
    if len(points_xy) < 3:
        return None
    try:
        hull = ConvexHull(points_xy)
    except QhullError:
        return None
    outline = points_xy[hull.vertices]
    # the width is the smallest, over the hull's edges, of the farthest vertex from its line
    depth = outline @ hull.equations[:, :2].T + hull.equations[:, 2]  # <= 0 inside
    if -np.max(np.min(depth, axis=0)) < MIN_OUTLINE_WIDTH_M:
        return None
    return outline


def point_inside(outline: np.ndarray, point: np.ndarray, margin: float) -> bool:
    """Whether `point` (2,) lies inside the convex `outline` (P, 2) by at least `margin`."""
    hull = ConvexHull(outline)
    # equations: (F, 3) with n . x + d <= 0 inside, n unit
    return bool(np.all(hull.equations[:, :2] @ point + hull.equations[:, 2] <= -margin))


def footprint_base(obj: SceneObject, points_table: np.ndarray,
                   may_extend: bool = True, on_table: bool = True) -> tuple[object | None, bool]:
    """(prism trimesh in the body frame, whether the outline was widened to the centre of mass),
    or (None, False) when the object does not stand on the table or has no outline.

    points_table: (N, 3) the object's observed points, table frame, metres.
    may_extend: widen the outline to an outside centre of mass (not for an object that touches
        another: it may lean on it, and a base under its centre would prop it up instead).
    on_table: False for an object resting on another (sim/pads.py): the base lies at its own
        lowest point, wherever that is.
    """
    verts = obj.collision_vertices_table(with_base=False)
    if not len(verts) or (on_table and verts[:, 2].min() > ON_TABLE_MAX_M):
        return None, False
    bottom = verts[:, 2].min()
    near = [verts[verts[:, 2] <= bottom + BOTTOM_BAND_M, :2]]
    if len(points_table):
        near.append(points_table[points_table[:, 2] <= OBSERVED_BAND_M, :2])
    near = np.concatenate(near, axis=0)
    outline = convex_outline(near)
    com_xy = com_table(obj)[:2]
    # A bottom that is a line (a faceted can lying on its side) spans no outline: the disc
    # around the centre of mass gives it one.
    extended = may_extend and (outline is None or not point_inside(outline, com_xy, COM_MARGIN_M))
    if extended:
        outline = convex_outline(np.concatenate([near, com_disc(com_xy)], axis=0))
    if outline is None:
        return None, False
    return outline_prism(obj, outline, bottom, bottom + BASE_THICKNESS_M), extended


def com_table(obj: SceneObject) -> np.ndarray:
    """(3,) the object's centre of mass, table frame, metres."""
    return transform_points(obj.table_from_body, np.asarray(obj.geometry.mass.com, float))


def com_disc(center_xy: np.ndarray) -> np.ndarray:
    """(12, 2) points on a circle of 2 * COM_MARGIN_M around center_xy (table xy, metres):
    what an outline takes in to reach a centre of mass."""
    angles = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    return center_xy + 2 * COM_MARGIN_M * np.stack([np.cos(angles), np.sin(angles)], axis=1)


def outline_prism(obj: SceneObject, outline: np.ndarray, low_z: float, high_z: float
                  ) -> trimesh.Trimesh:
    """The convex prism over a table-frame (P, 2) outline between heights low_z and high_z,
    in obj's body frame (a base or a pad of obj)."""
    prism_table = np.concatenate([np.column_stack([outline, np.full(len(outline), z)])
                                  for z in (low_z, high_z)], axis=0)
    prism_body = transform_points(np.linalg.inv(obj.table_from_body), prism_table)
    return trimesh.convex.convex_hull(np.round(prism_body, 7))


def rests_on_static(obj: SceneObject) -> bool:
    """Something static holds it from below: a static part among its supports that it does
    not only lean on (infer_supports lists what it touches when nothing is below it)."""
    return (any(s.startswith("static_") for s in obj.support)
            and set(obj.support) != set(obj.touching))


def add_footprint_bases(objects: list[SceneObject],
                        points_table: list[np.ndarray]) -> list[SceneObject]:
    """Copies of `objects` with a footprint base (base_part) for each object standing on the
    table, or resting on a static part (a bin floor), whose collision geometry is not a box
    (a box already stands on a flat face); run
    infer_supports first (an object touching another gets no centre-of-mass widening).

    points_table: one (N, 3) observed point array per object, table frame, metres."""
    based = []
    for obj, points in zip(objects, points_table):
        primitive = obj.geometry.primitive
        if primitive is not None and primitive.kind == "box":
            based.append(dataclasses.replace(obj, base_part=None))
            continue
        base, extended = footprint_base(obj, np.asarray(points, dtype=float).reshape(-1, 3),
                                        may_extend=not obj.touching)
        if base is None and rests_on_static(obj):  # a bin floor: fixed, flat, like the table
            base, extended = footprint_base(obj, np.zeros((0, 3)), may_extend=not obj.touching,
                                            on_table=False)
        flags = list(obj.flags) + ([FLAG_FOOTPRINT_EXTENDED] if extended else [])
        based.append(dataclasses.replace(obj, base_part=base, flags=sorted(set(flags))))
    return based


def _contacts(objects: list[SceneObject], table: TablePlane, cfg: SceneConfig,
              statics: Sequence):
    """(model, data) after one mj_collision of the objects as placed, margins CONTACT_GAP_M."""
    model = collision_model(objects, table, cfg, statics, where="support graph")
    model.geom_margin[:] = CONTACT_GAP_M
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    return model, data


def _world_part(model: mujoco.MjModel, geom: int) -> str:
    """What a worldbody geom belongs to: its static part (`static_00`) or the table."""
    name = model.geom(geom).name
    return name.split("_collision")[0] if name.startswith("static_") else "table"


def infer_supports(objects: list[SceneObject], table: TablePlane, cfg: SceneConfig,
                   statics: Sequence = ()) -> list[SceneObject]:
    """Copies of `objects` whose `support` lists what holds each up: "table", the names of the
    objects it rests on (contact normal mostly vertical, the other body below), else of those it
    leans on (mostly horizontal contact); [] when nothing touches it (it would fall); and whose
    `touching` lists the other bodies it touches sideways."""
    if not objects:
        return []
    model, data = _contacts(objects, table, cfg, statics)
    body_names = {model.body(obj.name).id: obj.name for obj in objects}
    below: dict[str, set[str]] = {obj.name: set() for obj in objects}
    beside: dict[str, set[str]] = {obj.name: set() for obj in objects}
    for i in range(data.ncon):
        contact = data.contact[i]
        if contact.dist > CONTACT_GAP_M:
            continue
        b1, b2 = (int(model.geom_bodyid[g]) for g in (contact.geom1, contact.geom2))
        normal = np.asarray(contact.frame[:3], dtype=float)  # from geom1 to geom2
        for me, other, other_geom, up in ((b2, b1, contact.geom1, normal[2]),
                                          (b1, b2, contact.geom2, -normal[2])):
            if me not in body_names:
                continue
            other_name = body_names.get(other) or _world_part(model, other_geom)
            if abs(up) >= VERTICAL_NORMAL_Z and up > 0:
                below[body_names[me]].add(other_name)
            elif abs(up) < VERTICAL_NORMAL_Z:
                beside[body_names[me]].add(other_name)
    placed = []
    for obj in objects:
        lowest = obj.collision_vertices_table()[:, 2].min()
        support = below[obj.name] | ({"table"} if lowest <= TABLE_GAP_M else set())
        touching = beside[obj.name] - support
        placed.append(dataclasses.replace(obj, support=sorted(support or touching),
                                          touching=sorted(touching)))
    return placed


def support_order(objects: list[SceneObject]) -> list[str]:
    """Object names bottom-up along the support graph (what an object rests on comes first;
    ties and cycles in scene order)."""
    names = [obj.name for obj in objects]
    depth = {name: 0 for name in names}
    support = {obj.name: [s for s in obj.support if s in depth] for obj in objects}
    for _ in names:  # longest-path depth, at most N relaxations
        for name in names:
            depth[name] = max([depth[name]] + [depth[s] + 1 for s in support[name]
                                                if depth[s] + 1 <= len(names)])
    return sorted(names, key=lambda n: (depth[n], names.index(n)))
