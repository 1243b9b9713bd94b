"""Support pads: widen a lower object's top where the photo shows an object resting on it.

An object stacked on another hides the lower one's top, so the lower object's completed top
is often smaller than the real one and the upper object's centre of mass ends up over air:
the first validation step tips it off. The photo shows the upper object resting there, so the
lower top reaches at least under its centre of mass. add_support_pads gives the lower object
a thin convex prism (PAD_THICKNESS_M, collision only, no mass, `<name>_pad_NN`) whose top lies
at the upper object's lowest collision point and whose outline is the convex hull of the lower
object's top (its collision vertices within TOP_BAND_M of that height) and a disc of
2 * COM_MARGIN_M around the upper object's centre of mass. Only when the centre of mass does
not already lie over that top by COM_MARGIN_M. The upper object first gets a footprint base at
its own lowest point (sim/support.py; unless it has one), so flat meets flat instead of a
completed bulge rocking on the pad. An object resting on several objects is
left alone (their tops together may hold it). The lower object's footprint base is then widened
to the pair's common centre of mass when that lies outside it (widen_base), or the pad would
only move the tipping down one level.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import trimesh

from real2sim.sim.scene import SceneObject
from real2sim.sim.support import (COM_MARGIN_M, com_disc, com_table, convex_outline,
                                  footprint_base, outline_prism, point_inside)
from real2sim.transforms import transform_points

PAD_THICKNESS_M = 0.002  # the prism's height
TOP_BAND_M = 0.006  # lower-object vertices this close below the contact height form its top
FLAG_PADDED = "support_pad"  # on the lower object: it got a pad under an object above


def support_pad(lower: SceneObject, upper: SceneObject) -> trimesh.Trimesh | None:
    """The pad (body frame of `lower`) that holds `upper` up, or None when lower's top already
    lies under upper's centre of mass (or lower has no top at that height)."""
    height = upper.collision_vertices_table()[:, 2].min()
    verts = lower.collision_vertices_table()
    top = verts[(verts[:, 2] >= height - TOP_BAND_M), :2]
    com_xy = com_table(upper)[:2]
    outline = convex_outline(top)
    if outline is not None and point_inside(outline, com_xy, COM_MARGIN_M):
        return None
    outline = convex_outline(np.concatenate([top, com_disc(com_xy)], axis=0))
    if outline is None:
        return None
    return outline_prism(lower, outline, height - PAD_THICKNESS_M, height)


def widen_base(lower: SceneObject, upper: SceneObject) -> SceneObject:
    """lower with its footprint base widened to hold the pair: when the common centre of
    mass of lower and upper falls outside the base, the base outline takes a disc around it
    (the photo shows the pair standing, so the real base reaches there)."""
    if lower.base_part is None:
        return lower
    masses = [lower.geometry.mass.mass, upper.geometry.mass.mass]
    com_xy = (masses[0] * com_table(lower)[:2] + masses[1] * com_table(upper)[:2]) / sum(masses)
    base_table = transform_points(lower.table_from_body, np.asarray(lower.base_part.vertices))
    outline = convex_outline(base_table[:, :2])
    if outline is None or point_inside(outline, com_xy, COM_MARGIN_M):
        return lower
    outline = convex_outline(np.concatenate([outline, com_disc(com_xy)], axis=0))
    base = outline_prism(lower, outline, base_table[:, 2].min(), base_table[:, 2].max())
    return dataclasses.replace(lower, base_part=base)


def add_support_pads(objects: list[SceneObject]) -> list[SceneObject]:
    """Copies of `objects` where each object resting on exactly one other object (support from
    infer_supports, not the table) gives that object a pad when it needs one."""
    by_name = {obj.name: i for i, obj in enumerate(objects)}
    out = list(objects)
    for upper in objects:
        below = [s for s in upper.support if s in by_name and s not in upper.touching]
        if len(below) != 1 or "table" in upper.support:
            continue
        i, j = by_name[below[0]], by_name[upper.name]
        if out[j].base_part is None:  # a flat bottom, or it rocks on its completed bulge
            base, _ = footprint_base(out[j], np.zeros((0, 3)), may_extend=not upper.touching,
                                     on_table=False)
            out[j] = dataclasses.replace(out[j], base_part=base)
        upper = out[j]
        pad = support_pad(out[i], upper)
        if pad is not None:
            padded = dataclasses.replace(out[i], pads=[*out[i].pads, pad],
                                         flags=sorted(set(out[i].flags) | {FLAG_PADDED}))
            out[i] = widen_base(padded, upper)
    return out
