"""The training-free perception backend (ObPose-style geometric baseline).

backproject -> denoise -> table plane -> dropped depth filled (perception/dropout.py) ->
table-frame points -> segment -> per object: box, completion, box refit over completed +
observed points (the paper's refinement), grid in the refined box -> flags. Flags:
"cut_by_border" (object pixels within border_margin_px of the image border), "small" (largest
box extent < SMALL_OBJECT_M).
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from real2sim.config import PerceptionConfig
from real2sim.perception.backproject import backproject_depth
from real2sim.perception.boxes import fit_min_volume_box
from real2sim.perception.completion import (complete_geometric, complete_observed_only,
                                            occupied_points_table)
from real2sim.perception.denoise import remove_outliers
from real2sim.perception.dropout import fill_dropout, with_filled_points
from real2sim.perception.plane import fit_support_plane
from real2sim.perception.segment import segment_scene
from real2sim.perception.support import raise_box, stand_on_base, with_floor_under
from real2sim.transforms import transform_points
from real2sim.types import (ObjectEstimate, OccupancyGrid, OrientedBox, PerceptionResult,
                            RGBDFrame, TablePlane)

SMALL_OBJECT_M = 0.03


def flag_object(pixel_indices: np.ndarray, extents: np.ndarray, frame: RGBDFrame,
                cfg: PerceptionConfig) -> list[str]:
    """Documented flags of one object (module docstring)."""
    h, w = frame.depth_m.shape
    rows, cols = np.divmod(pixel_indices, w)
    m = cfg.border_margin_px
    flags = []
    if (rows.min() < m or cols.min() < m or rows.max() >= h - m or cols.max() >= w - m):
        flags.append("cut_by_border")
    if float(np.max(extents)) < SMALL_OBJECT_M:
        flags.append("small")
    return flags


def sort_key(obj: ObjectEstimate) -> tuple[float, float]:
    """Box centre x then y in the table frame, rounded to millimetres (stable under float noise)."""
    return (round(float(obj.box.center[0]), 3), round(float(obj.box.center[1]), 3))


def carve_object(points_table: np.ndarray, table: TablePlane, frame: RGBDFrame,
                 cfg: PerceptionConfig, lap: Callable[[str], None] = lambda name: None
                 ) -> tuple[OrientedBox, OccupancyGrid]:
    """Box and carved occupancy of one object from its (N, 3) observed table-frame points:
    box, free-space carving, box refit over completed + observed points (the paper's
    refinement), carving again in the refit box. The learned completion starts from this.
    lap(stage name) is called after each step (timings)."""
    box = fit_min_volume_box(points_table, upright=True)
    lap("boxes")
    grid = complete_geometric(points_table, box, table, frame, cfg)
    completed = occupied_points_table(grid, box)
    lap("completion")
    box = fit_min_volume_box(np.vstack([points_table, completed]), upright=True)
    lap("boxes")
    return box, complete_geometric(points_table, box, table, frame, cfg)


def perceive_geometric(frame: RGBDFrame, cfg: PerceptionConfig, complete: bool = True,
                       edge_keep=None, crease_judge=None, colour_judge=None,
                       depth_judge=None) -> PerceptionResult:
    """Perceive the table and the objects on it from one RGB-D frame without learning.

    complete=True: geometric completion (free-space carving + fill to the table) and a box
    refit; False: ObPose's observed-only boxes with the extruded convex hull as occupancy.
    edge_keep: a further segmentation cue (segment.component_labels), e.g. the learned
    affinity of model/segment_learned.py; None: geometric cues only. crease_judge and
    colour_judge, depth_judge: override cfg.crease_join, cfg.colour_join and cfg.depth_join
    (segment.component_labels).
    Objects are sorted by box centre x, then y (table frame, mm). Returns no objects (an empty list)
    rather than failing when the table is bare; raises PerceptionError when no table is found.
    """
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[name] = timings.get(name, 0.0) + now - clock
        clock = now

    points_cam, colors, pixel_indices = backproject_depth(frame)
    returns = (points_cam, pixel_indices)  # before denoising, for the dropout fill
    lap("backproject")
    points_cam, colors, pixel_indices, _ = remove_outliers(points_cam, colors, pixel_indices, cfg)
    lap("denoise")
    table = fit_support_plane(points_cam, colors, frame, cfg)
    lap("plane")
    filled_regions = None
    if cfg.fill_dropout:
        frame, filled, filled_regions = fill_dropout(frame, table, *returns)
        points_cam, colors, pixel_indices = with_filled_points(frame, filled, points_cam,
                                                               colors, pixel_indices)
        lap("dropout")
    points_table = transform_points(table.table_from_cam, points_cam)
    seg = segment_scene(points_table, colors, pixel_indices, table, frame, cfg, edge_keep,
                        crease_judge, colour_judge, depth_judge, filled_regions)
    lap("segment")
    objects, statics = [], seg.statics
    for idx, seg_flags in zip(seg.objects, seg.object_flags):
        obj_points = points_table[idx]
        base_z, base_table, base_points = stand_on_base(table, obj_points, seg_flags)
        if "on_container_floor" in seg_flags:
            statics = with_floor_under(statics, obj_points, base_z)
        if complete:
            box, grid = carve_object(base_points, base_table, frame, cfg, lap)
        else:
            box = fit_min_volume_box(base_points, upright=True)
            lap("boxes")
            grid = complete_observed_only(base_points, box, cfg)
        box = raise_box(box, base_z)
        lap("completion")
        objects.append(ObjectEstimate(points_table=obj_points, colors=colors[idx],
                                      pixel_indices=pixel_indices[idx], box=box, grid=grid,
                                      flags=flag_object(pixel_indices[idx], box.extents,
                                                        frame, cfg) + seg_flags))
    objects.sort(key=sort_key)
    labels = np.where(frame.depth_m.reshape(-1) > 0, 0, -1).astype(np.int32)
    for k, obj in enumerate(objects):
        labels[obj.pixel_indices] = k + 1
    lap("labels")
    return PerceptionResult(table=table, objects=objects,
                            labels=labels.reshape(frame.depth_m.shape), timings_s=timings,
                            excluded=seg.excluded, statics=statics)
