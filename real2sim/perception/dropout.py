"""Depth the sensor dropped on an object, filled from the object's own scattered returns.

Black and shiny surfaces return depth in scattered patches only (RealSense-class sensors; the
synthetic sensor's material dropout): a black can may keep 5 % of its pixels. Those few
returns are too sparse to survive denoising or to make a component of the size bar, so the
object is lost (issue 11: "missed thin, black and transparent objects"). Here a region of
missing depth that stands free on the support (the valid ring around it is mostly support)
and whose inside holds returns clearly above that support (the object's own surface, not the
table seen through a hole) has the missing pixels that look like those returns (colour)
filled from the plane through their nearest returns; the filled surface then segments, carves
and completes like any other, and what segments inside one filled region is one object
(join_within_regions). A hole on the table (its returns lie on the table), a stereo
shadow beside an object (it shows the table's colour), lines of missing depth along edges
(no core) and the background beyond the table (too large, or cut by the image border) are
left as they are.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from real2sim.perception.backproject import backproject_pixels
from real2sim.transforms import transform_points
from real2sim.types import RGBDFrame, TablePlane

CLOSE_PX = 4  # returns in patches up to ~2 x this wide count as inside the region around them
MIN_REGION_PX = 150  # missing pixels of a region (issue 11's 150-pixel bar for what is found)
CORE_PX = 3  # a region holds missing pixels this far inside its missing area: a blotch, not
MIN_CORE_PX = 30  # the 1-3 px lines of missing depth along a bin's or a box's edges
MAX_REGION_SHARE = 0.1  # of the image: larger holes are the background beyond the table
MIN_RETURNS = 10  # raised returns inside a region: fewer are flying pixels, not a surface
RAISED_M = 0.005  # a return this far above the support is on an object (issue 11: 5 mm)
MIN_RAISED_SHARE = 0.6  # and most of the region's returns are
FILL_RADIUS_PX = 12  # a missing pixel takes depth from raised returns this close in the image
NEIGHBOURS = 8  # ... the plane through this many nearest (one noisy return does not set it)
RING_PX = 3  # the valid pixels this close around a region show what it stands on ...
SUPPORT_QUANTILE = 0.25  # ... at this quantile of their heights (a taller neighbour is higher)
# and most of them are support: the object stands free. Where it touches others or kept part of
# its depth, the filled surface joined it to its neighbours (dev scenes: a shiny plate to the
# bowl on it, dark kit pieces to what they lie against), and the hole joins
# (perception/holes.py) already make one object of a dark surface that kept patches
MAX_RAISED_RING = 0.3


def fill_dropout(frame: RGBDFrame, table: TablePlane, points_cam: np.ndarray,
                 pixel_indices: np.ndarray) -> tuple[RGBDFrame, np.ndarray, np.ndarray]:
    """(the frame with the dropped depth of objects filled, (M,) int64 flat indices of the
    filled pixels, ascending, (H * W,) int32 the filled region of each pixel, its returns
    included, 1.. (0: none)). points_cam (N, 3), pixel_indices (N,): the frame's every return
    as backproject_depth gives them (before denoising: a scattered return is what a noise
    filter drops). The frame is returned as it is when nothing is filled."""
    depth = np.asarray(frame.depth_m)
    valid = np.isfinite(depth) & (depth > 0)
    regions, n_regions = ndimage.label(
        ndimage.binary_closing(~valid, iterations=CLOSE_PX))
    none = np.zeros(depth.size, np.int32)
    if n_regions == 0:
        return frame, np.zeros(0, np.int64), none
    flat = regions.reshape(-1)
    missing_px = np.bincount(flat[~valid.reshape(-1)], minlength=n_regions + 1)
    core = ndimage.binary_erosion(~valid, iterations=CORE_PX, border_value=1).reshape(-1)
    core_px = np.bincount(flat[core], minlength=n_regions + 1)
    candidates = np.flatnonzero((missing_px >= MIN_REGION_PX) & (core_px >= MIN_CORE_PX)
                                & (missing_px <= MAX_REGION_SHARE * depth.size))
    border = np.unique(np.concatenate([regions[0], regions[-1], regions[:, 0], regions[:, -1]]))
    candidates = np.setdiff1d(candidates, np.append(border, 0))
    if len(candidates) == 0:
        return frame, np.zeros(0, np.int64), none
    height = np.full(depth.size, np.nan)
    height[pixel_indices] = transform_points(table.table_from_cam, points_cam)[:, 2]
    height = height.reshape(depth.shape)
    slices = ndimage.find_objects(regions)
    out = depth.astype(np.float32).copy()
    filled_regions = np.zeros(depth.shape, np.int32)
    filled = []
    for region in candidates:
        window = _padded(slices[region - 1], RING_PX, depth.shape)
        mask = regions[window] == region
        found = _raised_returns(mask, valid[window], height[window])
        if found is None:
            continue
        sources, ring = found
        targets = np.argwhere(mask & ~valid[window]
                              & _looks_like(frame.color[window], sources, ring))
        values = _nearest_depth(sources, depth[window][tuple(sources.T)], targets)
        keep = np.isfinite(values)
        rows, cols = targets[keep].T
        if len(rows) == 0:
            continue
        out[window][rows, cols] = values[keep]
        filled_regions[window][mask] = len(filled) + 1
        filled.append((rows + window[0].start) * depth.shape[1] + cols + window[1].start)
    if not filled:
        return frame, np.zeros(0, np.int64), none
    return (RGBDFrame(frame.color, out, frame.intrinsics, frame.scene_from_cam,
                      frame.downsample_factor), np.sort(np.concatenate(filled)).astype(np.int64),
            filled_regions.reshape(-1))


def _padded(window: tuple[slice, slice], pad: int, shape: tuple[int, int]
            ) -> tuple[slice, slice]:
    """The (rows, cols) slices grown by pad pixels on every side, within the image shape."""
    return tuple(slice(max(s.start - pad, 0), min(s.stop + pad, n))
                 for s, n in zip(window, shape))


def _raised_returns(mask: np.ndarray, valid: np.ndarray, height: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray] | None:
    """((S, 2) row, column of the returns inside a region (bool image mask) that stand RAISED_M
    above its local support, (R, 2) those of the support: the valid ring around the region
    no higher than that), or None when the raised returns are too few or not most of the
    region's returns, or the ring is not mostly support. The support is a low quantile of
    the ring's heights (the table, or a bin's floor; never below the table)."""
    ring = ndimage.binary_dilation(mask, iterations=RING_PX) & ~mask & valid
    if not ring.any():
        return None
    # never below the table: a hole at the table's far edge has the floor in its ring
    support = max(float(np.quantile(height[ring], SUPPORT_QUANTILE)), 0.0)
    inside = mask & valid
    raised = inside & (height > support + RAISED_M)
    n_raised = int(raised.sum())
    if n_raised < MIN_RETURNS or n_raised < MIN_RAISED_SHARE * int(inside.sum()):
        return None
    if np.mean(height[ring] > support + RAISED_M) > MAX_RAISED_RING:
        return None
    return np.argwhere(raised), np.argwhere(ring & (height <= support + RAISED_M))


def _looks_like(color: np.ndarray, sources: np.ndarray, support: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels of the (H, W, 3) colour window nearer (RGB) to the median colour of
    the raised returns at (S, 2) than to that of the support at (R, 2): a stereo shadow beside
    an object shows the table, the object's dropped pixels show the object."""
    color = color.astype(np.float64)
    own = np.median(color[tuple(sources.T)], axis=0)
    if len(support) == 0:
        return np.ones(color.shape[:2], bool)
    under = np.median(color[tuple(support.T)], axis=0)
    return (np.linalg.norm(color - own, axis=2) < np.linalg.norm(color - under, axis=2))


def _nearest_depth(source_rc: np.ndarray, source_depth: np.ndarray, target_rc: np.ndarray
                   ) -> np.ndarray:
    """(T,) float: per missing pixel (T, 2) row, column, the depth of the plane (in pixel
    coordinates) fitted by least squares to its NEIGHBOURS nearest returns (S, 2) within
    FILL_RADIUS_PX, clipped to their range (a slope, e.g. a can's side seen obliquely, is
    followed; nothing is extrapolated beyond the returns); NaN when none is that close."""
    k = min(NEIGHBOURS, len(source_rc))
    dist, idx = cKDTree(source_rc.astype(np.float64)).query(target_rc.astype(np.float64), k=k)
    dist, idx = dist.reshape(len(target_rc), k), idx.reshape(len(target_rc), k)
    near = dist <= FILL_RADIUS_PX
    offsets = source_rc[idx].astype(np.float64) - target_rc[:, None, :]
    design = np.concatenate([np.ones_like(offsets[..., :1]), offsets], axis=2) * near[..., None]
    values = source_depth[idx].astype(np.float64) * near
    normal = np.einsum("tki,tkj->tij", design, design) + 1e-6 * np.eye(3)
    coef = np.linalg.solve(normal, np.einsum("tki,tk->ti", design, values)[..., None])[..., 0]
    low = np.where(near, source_depth[idx], np.inf).min(axis=1)
    high = np.where(near, source_depth[idx], -np.inf).max(axis=1)
    out = np.clip(coef[:, 0], low, high)
    out[near.sum(axis=1) < 3] = np.nan
    return out


def with_filled_points(frame: RGBDFrame, filled_px: np.ndarray, points_cam: np.ndarray,
                       colors: np.ndarray, pixel_indices: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (N, 3) camera-frame points, (N, 3) colours and (N,) pixel indices of a cloud with
    the filled pixels of fill_dropout's frame added, pixel indices ascending as
    backproject_depth gives them."""
    if len(filled_px) == 0:
        return points_cam, colors, pixel_indices
    only = np.zeros(frame.depth_m.size, np.float32)
    only[filled_px] = np.asarray(frame.depth_m).reshape(-1)[filled_px]
    new_points, new_pixels = backproject_pixels(only.reshape(frame.depth_m.shape),
                                                frame.intrinsics)
    new_colors = np.asarray(frame.color).reshape(-1, 3)[new_pixels].astype(np.float64) / 255.0
    pixels = np.concatenate([pixel_indices, new_pixels])
    order = np.argsort(pixels, kind="stable")
    return (np.vstack([points_cam, new_points])[order], np.vstack([colors, new_colors])[order],
            pixels[order])


def join_within_regions(labels: np.ndarray, pixel_indices: np.ndarray,
                        regions: np.ndarray | None) -> np.ndarray:
    """(N,) labels of the points at (N,) pixel indices, with the components that lie mostly
    in one filled region of fill_dropout's (H * W,) regions joined: the region stands free on
    the support, so it is one object, which a gap in the fill or a step between the planes of
    two groups of returns had cut (a black marker came out in two pieces)."""
    if regions is None or not regions.any():
        return labels
    region_of = regions[pixel_indices]
    out = labels.copy()
    for region in np.unique(region_of[region_of > 0]):
        inside = [k for k in np.unique(labels[region_of == region])
                  if np.mean(region_of[labels == k] == region) >= 0.5]
        if len(inside) > 1:
            out[np.isin(labels, inside)] = min(inside)
    return out
