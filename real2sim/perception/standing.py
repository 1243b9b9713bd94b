"""Whether a low or small component stands off its support like an object: the tests of
segment.py's noise rule that look at a component's image neighbourhood (its module
docstring says when each applies and why)."""
from __future__ import annotations

import numpy as np
from scipy import ndimage

THIN_STEP_M = 0.003  # a low component rises this much above its ring
THIN_RING_PX = 4  # width of the support ring a low component is compared with
SMALL_RIM_STEP_M = 0.004  # a small lone component's rim stands this far above its ring
SMALL_RIM_SHARE = 0.45  # and at this share of its own top (90th percentile height), at least
SMALL_RIM_PX = 2  # width of the rim, pixels
SPECK_POINTS = 20  # a neighbouring component this small does not stop one being alone
ISOLATION_PX = 6  # a lone component has no other component this near in the image


def _window(members_pixels: np.ndarray, shape: tuple[int, int], margin: int
            ) -> tuple[tuple[slice, slice], np.ndarray]:
    """(window, inside) of a component: its bounding window grown by margin pixels (within the
    image) and its pixels there."""
    rows, cols = np.divmod(members_pixels, shape[1])
    r0, r1 = max(rows.min() - margin, 0), min(rows.max() + margin + 1, shape[0])
    c0, c1 = max(cols.min() - margin, 0), min(cols.max() + margin + 1, shape[1])
    inside = np.zeros((r1 - r0, c1 - c0), bool)
    inside[rows - r0, cols - c0] = True
    return (slice(r0, r1), slice(c0, c1)), inside


def _support_ring(members_pixels: np.ndarray, shape: tuple[int, int]
                  ) -> tuple[tuple[slice, slice], np.ndarray, np.ndarray]:
    """(window, inside, ring) of a component: _window with THIN_RING_PX, and the THIN_RING_PX
    ring of pixels around it."""
    window, inside = _window(members_pixels, shape, THIN_RING_PX)
    ring = ndimage.binary_dilation(inside, np.ones((3, 3), bool), THIN_RING_PX) & ~inside
    return window, inside, ring


def _median_ring_height(window, ring: np.ndarray, support_height: np.ndarray,
                        shape: tuple[int, int]) -> float | None:
    ring_h = support_height.reshape(shape)[window][ring]
    ring_h = ring_h[np.isfinite(ring_h)]
    return float(np.median(ring_h)) if len(ring_h) else None


def steps_up_from_support(members_pixels: np.ndarray, mean_height: float,
                          support_height: np.ndarray, shape: tuple[int, int]) -> bool:
    """True when a low component (pixels members_pixels, mean height mean_height) rises
    THIN_STEP_M above the support pixels of a THIN_RING_PX ring around it; support_height:
    (H*W,) float heights of support pixels, NaN elsewhere."""
    window, _, ring = _support_ring(members_pixels, shape)
    ring_h = _median_ring_height(window, ring, support_height, shape)
    return ring_h is None or mean_height - ring_h >= THIN_STEP_M


def sharp_rim(members_pixels: np.ndarray, heights: np.ndarray, support_height: np.ndarray,
              shape: tuple[int, int]) -> bool:
    """True when a component's SMALL_RIM_PX rim stands SMALL_RIM_STEP_M and SMALL_RIM_SHARE of
    its top above the support ring (module docstring). heights: (n,) of members_pixels."""
    window, inside, ring = _support_ring(members_pixels, shape)
    ring_h = _median_ring_height(window, ring, support_height, shape)
    if ring_h is None:
        return True  # nothing to compare with: left to the other rules
    rim = inside & ~ndimage.binary_erosion(inside, np.ones((3, 3), bool), SMALL_RIM_PX)
    height_img = np.full(inside.shape, np.nan)
    rows, cols = np.divmod(members_pixels, shape[1])
    height_img[rows - window[0].start, cols - window[1].start] = heights
    step = float(np.nanmedian(height_img[rim])) - ring_h
    top = float(np.percentile(heights, 90)) - ring_h
    return step >= SMALL_RIM_STEP_M and step >= SMALL_RIM_SHARE * top


def stands_alone(comp: int, members_pixels: np.ndarray, label_image: np.ndarray,
                 sizes: np.ndarray, shape: tuple[int, int]) -> bool:
    """True when no point of another component of SPECK_POINTS or more points lies within
    ISOLATION_PX pixels of component comp in the image (across depth holes, so the pieces of
    a dark object that its holes cut apart are not each alone). label_image: (H*W,)
    component label per pixel, -1 where none; sizes: points per label."""
    window, inside = _window(members_pixels, shape, ISOLATION_PX)
    near = ndimage.binary_dilation(inside, np.ones((3, 3), bool), ISOLATION_PX)
    others = label_image.reshape(shape)[window][near]
    others = others[(others >= 0) & (others != comp)]
    return not np.any(sizes[others] >= SPECK_POINTS)
