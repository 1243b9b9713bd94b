"""An upright box's top at its object's observed top, not at the top face's highest noise.

The upright min-volume box (perception/boxes.py, and the learned refit) encloses every point
it is given, so where the camera sees the top, the box's top lies at the highest of that
face's noisy returns: over the 100 held-out scenes (docs/results.md, "Session 32") box bottoms
were exact (median +0.01 mm) and box tops +2.4 mm above the truth (+4 to +9 mm on flat tops:
books, phones, plates), the highest return +3.2 mm over the true top. The box is the body's
frame and the pose scene.json reports, so its centre stood 1.2 mm high. A box whose top the
observed points set (the top within TOP_SET_BY_POINTS_M of their highest) has it lowered to
the top_quantile percentile of their heights; the occupancy grid is re-expressed in the moved
box, so the shape, and what is simulated, stay where they were.

Off by default (perception.box_top_quantile = 100): at 99, whole builds of the 100 held-out
scenes gained on the pose (matched centres 5.7 -> 5.5 mm, the geometric backend's 6.7 -> 5.9;
scenes repaired 4 -> 1) but the carving fallback reverted 31 learned shapes instead of 17
(DHD 7.36 -> 7.41 mm, volume IoU 0.4305 -> 0.4297), although the visual meshes stay put and
the collision hulls within 0.1 mm in the world (CoACD, given the mesh in the moved frame, cuts
hulls a face or two different): which of the two, the moved body origin or those hulls, flips
the marginal validations is not yet known (docs/results.md, "Session 32").
"""
from __future__ import annotations

import numpy as np

from real2sim.types import ObjectEstimate, OccupancyGrid, OrientedBox

UPRIGHT_COS = 0.999  # a box axis this close to the table normal makes the box upright
TOP_SET_BY_POINTS_M = 0.003  # a top this close to the highest point was set by the points
MIN_HEIGHT_SHARE = 0.5  # the lowered box keeps at least this share of its height


def lowered_top(box: OrientedBox, grid: OccupancyGrid, heights: np.ndarray,
                top_quantile: float) -> tuple[OrientedBox, OccupancyGrid]:
    """(box, grid) with the box's top at the top_quantile percentile of heights (the observed
    points' table z), lowered by at most MIN_HEIGHT_SHARE of its height, the grid moved to stay
    put in the table frame; both unchanged when the box is not upright, its top was not set by
    the points, or the percentile is not below it."""
    rotation = np.asarray(box.rotation, float)
    axis = int(np.argmax(np.abs(rotation[2])))
    extents = np.asarray(box.extents, float)
    if len(heights) == 0 or abs(rotation[2, axis]) < UPRIGHT_COS:
        return box, grid
    top = float(box.center[2]) + 0.5 * extents[axis]
    drop = top - float(np.percentile(heights, top_quantile))
    if drop <= 0.0 or top - float(heights.max()) > TOP_SET_BY_POINTS_M:
        return box, grid
    drop = min(drop, (1.0 - MIN_HEIGHT_SHARE) * extents[axis])
    extents = extents.copy()
    extents[axis] -= drop
    up = np.array([0.0, 0.0, 0.5 * drop])
    moved = OrientedBox(np.asarray(box.center, float) - up, rotation, extents)
    grid = OccupancyGrid(grid.occupancy, np.asarray(grid.origin_box, float) + rotation.T @ up,
                         grid.voxel_size)
    return moved, grid


def lower_box_tops(objects: list[ObjectEstimate], top_quantile: float) -> None:
    """lowered_top for each object's box and grid, and for the carving it keeps for the
    fallback; in place. top_quantile 100 leaves every box as fitted."""
    if top_quantile >= 100.0:
        return
    for obj in objects:
        heights = np.asarray(obj.points_table, float)[:, 2]
        obj.box, obj.grid = lowered_top(obj.box, obj.grid, heights, top_quantile)
        if obj.carved is not None:
            obj.carved = lowered_top(*obj.carved, heights, top_quantile)
