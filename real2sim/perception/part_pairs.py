"""What tells two crease-split parts of the segmentation graph apart: one object, or two?

The crease rule (perception/creases.merge_grounded_parts) joins two touching parts when both
stand on the support or one does not rest on top of the other. That is right for a cup's
inside and outside or the arms of an L, and wrong for two objects standing side by side: on
the 100 issue-10 held-out scenes, vetoing its joins between parts of different true objects
would raise the segmentation's recall from 0.74 to 0.80 (docs/results.md, Session 11). The
features below describe a pair so that a small classifier (perception/crease_judge.py),
trained on synthetic scenes with their masks, can keep such splits.

Per pair (the smaller part first, so the net need not learn the symmetry): sizes, the share
of their shared boundary, colour (mean RGB, chromaticity, brightness, histogram overlap),
heights of the lowest and top points, whether each stands on the support, whether one rests
on the other, how much of each footprint lies inside the other's, mean normals, how convex
the union is, and how far apart their centres are. Lengths are in centimetres.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from real2sim.perception.support import CONTACT_M, LOW_PERCENTILE, STACK_GAP_M

HULL_POINTS = 1500  # points of a part used for its hulls (seeded subsample), bounds the cost
# A round wall (a cup's or bowl's outside seen from one side): a circle fits its footprint
# within RIM_FIT_SHARE of its radius (RMS; a filled footprint, a box's top, fits no better
# than a third of it), the radius is at most RIM_MAX_RADIUS_M, and the other part lies
# inside it (RIM_INSIDE_SHARE of its points within the radius + RIM_MARGIN_M) up to the same
# rim height (tops within RIM_TOP_M): then the other part is its inside.
RIM_FIT_SHARE = 0.15
RIM_MAX_RADIUS_M = 0.15
RIM_INSIDE_SHARE = 0.8
RIM_MARGIN_M = 0.005
RIM_TOP_M = 0.015
HIST_BINS = 4  # per RGB channel, for the histogram overlap
FEATURE_NAMES = (
    "log_points_small", "log_points_large", "boundary_share", "log_boundary_edges",
    "rgb_distance", "chroma_distance", "brightness_difference", "histogram_overlap",
    "low_small_cm", "low_large_cm", "top_small_cm", "top_large_cm",
    "grounded_small", "grounded_large", "small_rests_on_large", "large_rests_on_small",
    "small_inside_large", "large_inside_small", "normal_z_small", "normal_z_large",
    "normal_cosine", "union_convexity", "centre_gap", "extent_small_cm", "extent_large_cm",
)


@dataclass(frozen=True)
class PartView:
    """The points above the support as the crease step sees them: parts (N,) labels 0..L-1,
    points (N, 3) table frame (metres), colors (N, 3) in [0, 1], normals (N, 3), the kept
    grid edges (E, 2), and pixels (N,) flat image indices."""

    parts: np.ndarray
    points: np.ndarray
    colors: np.ndarray
    normals: np.ndarray
    edges: np.ndarray
    pixels: np.ndarray


def _subsample(idx: np.ndarray) -> np.ndarray:
    if len(idx) <= HULL_POINTS:
        return idx
    return idx[np.random.default_rng(0).choice(len(idx), HULL_POINTS, replace=False)]


def _hull(points: np.ndarray, dims: int):
    try:
        return ConvexHull(points[:, :dims])
    except (QhullError, ValueError):
        return None


def _inside_share(points_xy: np.ndarray, hull) -> float:
    """Share of points_xy (M, 2) inside a 2D hull (within STACK_GAP_M / 3 of it)."""
    if hull is None or len(points_xy) == 0:
        return 0.0
    dist = points_xy @ hull.equations[:, :2].T + hull.equations[:, 2]
    return float(np.mean(np.all(dist <= STACK_GAP_M / 3, axis=1)))


class _PartStats:
    """Per-part summaries, computed once per part and shared by its pairs."""

    def __init__(self, view: PartView, part: int):
        idx = np.flatnonzero(view.parts == part)
        pts, cols = view.points[idx], view.colors[idx]
        self.n = len(idx)
        self.low, self.top = np.percentile(pts[:, 2], [LOW_PERCENTILE, 95])
        self.rgb = cols.mean(axis=0)
        self.chroma = self.rgb / max(float(self.rgb.sum()), 1e-6)
        bins = np.clip((cols * HIST_BINS).astype(int), 0, HIST_BINS - 1)
        code = (bins[:, 0] * HIST_BINS + bins[:, 1]) * HIST_BINS + bins[:, 2]
        self.hist = np.bincount(code, minlength=HIST_BINS ** 3) / max(self.n, 1)
        normal = view.normals[idx].mean(axis=0)
        self.normal = normal / max(float(np.linalg.norm(normal)), 1e-9)
        self.centre = pts.mean(axis=0)
        self.sample = pts[_subsample(np.arange(self.n))]
        self.hull2 = _hull(self.sample, 2)
        self.hull3 = _hull(self.sample, 3)
        self.extent = float(np.ptp(pts, axis=0).max()) if self.n else 0.0
        self.radius = float(np.linalg.norm(pts - self.centre, axis=1).mean()) if self.n else 0.0

    @property
    def volume(self) -> float:
        return self.hull3.volume if self.hull3 is not None else 0.0


def _circle(xy: np.ndarray) -> tuple[np.ndarray, float, float]:
    """(centre (2,), radius, RMS distance to the circle) of the least-squares (Kasa) circle
    through xy (M, 2)."""
    design = np.c_[xy, np.ones(len(xy))]
    (a, b, c), *_ = np.linalg.lstsq(design, -(xy ** 2).sum(axis=1), rcond=None)
    centre = -0.5 * np.array([a, b])
    radius = float(np.sqrt(max(centre @ centre - c, 0.0)))
    rms = float(np.sqrt(np.mean((np.linalg.norm(xy - centre, axis=1) - radius) ** 2)))
    return centre, radius, rms


def _inside_round_wall(wall: "_PartStats", other: "_PartStats") -> bool:
    if wall.n < 20 or abs(wall.top - other.top) > RIM_TOP_M:
        return False
    centre, radius, rms = _circle(wall.sample[:, :2])
    if rms > RIM_FIT_SHARE * radius or radius > RIM_MAX_RADIUS_M:
        return False
    inside = np.linalg.norm(other.sample[:, :2] - centre, axis=1) <= radius + RIM_MARGIN_M
    return float(inside.mean()) >= RIM_INSIDE_SHARE


def part_stats(view: PartView, pairs: np.ndarray) -> dict:
    """{part: its summaries} for the parts of pairs (P, 2); pass it to pair_features and
    hollow_pairs so a part's hulls are computed once."""
    return {int(p): _PartStats(view, int(p)) for p in np.unique(pairs)}


def hollow_pairs(view: PartView, pairs: np.ndarray, stats: dict | None = None) -> np.ndarray:
    """(P,) bool: one part of the pair is a round wall and the other lies inside it up to its
    rim, i.e. the inside and outside of one hollow object (a geometric test the judge may
    not overrule: in the synth data such pairs are few, and a real red mug's inside and
    outside differ in shading as much as two objects do)."""
    stats = part_stats(view, pairs) if stats is None else stats
    return np.array([_inside_round_wall(stats[int(p)], stats[int(q)])
                     or _inside_round_wall(stats[int(q)], stats[int(p)]) for p, q in pairs], bool)


def pair_features(view: PartView, pairs: np.ndarray, stats: dict | None = None) -> np.ndarray:
    """(P, len(FEATURE_NAMES)) float32 features of the part pairs (P, 2)."""
    out = np.zeros((len(pairs), len(FEATURE_NAMES)), np.float32)
    if len(pairs) == 0:
        return out
    stats = part_stats(view, pairs) if stats is None else stats
    a, b = view.parts[view.edges[:, 0]], view.parts[view.edges[:, 1]]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    for row, (p, q) in enumerate(pairs):
        s, t = stats[int(p)], stats[int(q)]
        if s.n > t.n:
            s, t = t, s
        shared = int(np.count_nonzero((lo == min(p, q)) & (hi == max(p, q))))
        union = _hull(np.vstack([s.sample, t.sample]), 3)
        convexity = (s.volume + t.volume) / union.volume if union is not None and \
            union.volume > 0 else 1.0
        out[row] = (
            np.log10(s.n), np.log10(t.n), shared / np.sqrt(s.n), np.log10(1 + shared),
            np.linalg.norm(s.rgb - t.rgb), np.linalg.norm(s.chroma - t.chroma),
            t.rgb.sum() - s.rgb.sum(), np.minimum(s.hist, t.hist).sum(),
            100 * s.low, 100 * t.low, 100 * s.top, 100 * t.top,
            s.low <= CONTACT_M, t.low <= CONTACT_M,
            s.low >= t.top - STACK_GAP_M, t.low >= s.top - STACK_GAP_M,
            _inside_share(s.sample[:, :2], t.hull2), _inside_share(t.sample[:, :2], s.hull2),
            s.normal[2], t.normal[2], float(s.normal @ t.normal), min(convexity, 2.0),
            np.linalg.norm(s.centre - t.centre) / max(s.radius + t.radius, 1e-6),
            100 * s.extent, 100 * t.extent,
        )
    return out
