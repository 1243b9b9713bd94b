"""Make room for a primitive collider that overlaps what no cut can make room in.

A primitive (box, cylinder, sphere, capsule) cannot be cut, and a static part (a bin's floor or
wall, the observed surface thickened behind it) or another primitive is not cut for it
(sim/trim.py). Before, such a primitive became its mesh's convex hull: 34 of the held-out
split's accepted primitives were lost so, most of them in bins and stacks, standing on a floor
whose slab rose 2-3 mm above their lowest points or with their unseen side grown into a wall.

Here the primitive gives up the overlap instead: its face nearest the contact normal moves
back by the depth (the opposite face stays), so it stays the same kind of primitive. Only
within bounds: the normal within MAX_TILT_DEG of that face's axis (or, for a round side, of
square to the axis), at most MAX_SHRINK_SHARE of the extent, and its observed points still
within the observed-point bars of its fit (they are where the camera saw it). Otherwise the
caller falls back to the hull.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from real2sim.config import CollisionConfig
from real2sim.geometry.primitives import (observed_errors, primitive_mass_properties,
                                          primitive_mesh)
from real2sim.transforms import transform_points

# contact normal to the face's axis at most; beyond, moving that face back leaves a slanted
# overlap or takes far more than it
MAX_TILT_DEG = 30.0
MAX_SHRINK_SHARE = 0.3  # at most this share of the primitive's extent along the axis is given up
SHRINK_MARGIN_M = 0.0002  # past the depth, so the faces end touching, not overlapping
FLAG_PRIMITIVE_SHRUNK = "primitive_shrunk"


def _shrunk_size(kind: str, size: np.ndarray, normal_local: np.ndarray, depth: float,
                 fitted: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(new size, centre shift, both primitive frame) that moves the face facing normal_local
    (unit, primitive frame, out of the primitive) back by depth, or None out of bounds.
    fitted: the size as fitted, before any shrink (the bound holds for all shrinks together)."""
    cos_max = math.cos(math.radians(MAX_TILT_DEG))
    size = np.asarray(size, dtype=float).copy()
    if kind == "box":
        axis = int(np.argmax(np.abs(normal_local)))
        along = abs(float(normal_local[axis]))
        direction = np.zeros(3)
        direction[axis] = math.copysign(1.0, normal_local[axis])
        index = axis
    elif kind == "sphere":
        along, direction, index = 1.0, normal_local, 0
    else:  # cylinder, capsule: the axis is local z; size = (radius, half length)
        axial = abs(float(normal_local[2]))
        radial = math.sqrt(max(0.0, 1.0 - axial ** 2))
        if axial >= cos_max:
            direction = np.array([0.0, 0.0, math.copysign(1.0, normal_local[2])])
            along, index = axial, 1
        elif radial >= cos_max:
            flat = np.array([normal_local[0], normal_local[1], 0.0])
            along, direction, index = radial, flat / np.linalg.norm(flat), 0
        else:
            return None
    if along < cos_max:
        return None
    amount = depth / along + SHRINK_MARGIN_M
    extent = 2.0 * fitted[index] + (2.0 * fitted[0] if kind == "capsule" and index == 1 else 0.0)
    left = size[index] - amount / 2.0
    if left <= 0.0 or fitted[index] - left > MAX_SHRINK_SHARE * extent / 2.0:
        return None  # (a capsule's caps count in its extent, not in its half length)
    size[index] = left
    return size, -direction * amount / 2.0


def shrink_primitive(obj, normal_table: np.ndarray, depth: float,
                     observed_table: np.ndarray | None, bars: CollisionConfig):
    """obj with its primitive collider shrunk out of an overlap depth (m) deep along
    normal_table (unit, table frame, pointing out of obj into what it overlaps), its mass
    recomputed at the same density and flag FLAG_PRIMITIVE_SHRUNK; None when out of bounds
    (module docstring) or when its observed points (table frame) would no longer meet bars'
    observed-point tolerances."""
    primitive = obj.geometry.primitive
    body_from_table = np.linalg.inv(obj.table_from_body)
    rotation = np.asarray(primitive.rotation_body, dtype=float)
    normal_local = rotation.T @ (body_from_table[:3, :3] @ np.asarray(normal_table, float))
    fit = obj.geometry.primitive_fit
    fitted = np.asarray((fit if fit is not None and fit.kind == primitive.kind else primitive).size,
                        dtype=float)
    found = _shrunk_size(primitive.kind, primitive.size, normal_local, depth, fitted)
    if found is None:
        return None
    size, shift = found
    pos = np.asarray(primitive.pos_body, dtype=float) + rotation @ shift
    if observed_table is not None and len(observed_table):
        seen_body = transform_points(body_from_table, np.asarray(observed_table, float))
        median, p90 = observed_errors(primitive.kind, size, (seen_body - pos) @ rotation)
        # a fit written whatever its error (--collision primitive) keeps at least its own
        if (median > max(bars.max_observed_median_m, primitive.observed_median_m)
                or p90 > max(bars.max_observed_p90_m, primitive.observed_p90_m)):
            return None
    shrunk = dataclasses.replace(primitive, size=np.round(size, 7), pos_body=pos)
    mass = obj.geometry.mass
    geometry = dataclasses.replace(
        obj.geometry, primitive=shrunk, collision_parts=[primitive_mesh(shrunk)],
        mass=primitive_mass_properties(shrunk, mass.mass / mass.volume_m3))
    return dataclasses.replace(obj, geometry=geometry,
                               flags=sorted(set(obj.flags) | {FLAG_PRIMITIVE_SHRUNK}))
