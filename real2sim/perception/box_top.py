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

On by default since session 33 (perception.box_top_quantile = 99; 100 keeps the fitted box):
over the 100 held-out scenes matched centres 5.7 -> 5.5 mm, scenes repaired 4 -> 1, and 98
instead of 96 of 99 scenes also stand under MuJoCo's default options; the visual meshes stay
put and the collision hulls within 0.1 mm in the world. The carving fallback reverts 31 learned
shapes instead of 17 because its all-carving attempts now stand under MuJoCo's defaults where
before none did and the learned scene was kept on the tie (docs/results.md, "Session 32" and
"Session 33").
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
    axis = box.up_axis(UPRIGHT_COS)
    if len(heights) == 0 or axis is None:
        return box, grid
    rotation = np.asarray(box.rotation, float)
    extents = np.asarray(box.extents, float)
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
