"""The arcs of a thin ring lying on the support, joined into one component.

A tin's lid lying open side up, a roll of tape or a bracelet is a ring of wall 1-2 cm high. The
camera sees the outside of its near arc and the inside of its far arc; where the two meet, at
the sides, the wall is seen edge-on (a few pixels, often lost, whose normals turn by 180 deg),
so the ring comes apart into two arcs. Each arc alone is under the size bar (held-out clutter
51: arcs of 97 and 100 voxels against 150), so the lid was lost (issue 11: thin objects of 5 mm
and more are found), or, seen closer, it became two objects. Here low components that lie
within 5 cm of each other and together trace most of one circle (radius 2-15 cm, their points
within a few millimetres of it, 240 deg or more of it covered) become one component; the size
bar and the other noise rules then judge the ring as a whole.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from real2sim.perception.cavity import fit_circle, sector_of
from real2sim.perception.creases import graph_components, label_members

MIN_ARC_POINTS = 10  # pieces smaller than this are specks, not arcs
MAX_RING_HEIGHT_M = 0.03  # a ring is low: 90 % of its points under this
ARC_GAP_M = 0.05  # arcs of one ring come this close (the wall seen edge-on between them is lost)
MIN_RADIUS_M, MAX_RADIUS_M = 0.02, 0.15
MAX_RESIDUAL_M = 0.003  # RMS distance of the joined points from their circle (in xy)
MIN_SECTORS = 24  # of sector_of's 36 10-deg sectors hold points: two arcs, not two pieces


def join_ring_arcs(labels: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N,) labels with the arcs of each ring (module docstring) relabelled to the lowest label
    among them; points (N, 3) table frame."""
    members_of = label_members(labels, int(labels.max()) + 1) if len(labels) else []
    arcs = [k for k, members in enumerate(members_of) if len(members) >= MIN_ARC_POINTS
            and np.percentile(points[members, 2], 90) < MAX_RING_HEIGHT_M]
    if len(arcs) < 2:
        return labels
    trees = [cKDTree(points[members_of[k], :2]) for k in arcs]
    pairs = [(i, j) for i in range(len(arcs)) for j in range(i + 1, len(arcs))
             if np.isfinite(trees[j].query(points[members_of[arcs[i]], :2], k=1,
                                           distance_upper_bound=ARC_GAP_M)[0]).any()]
    if not pairs:
        return labels
    group = graph_components(np.array(pairs), len(arcs))
    out = labels.copy()
    for g in np.unique(group):
        together = [arcs[i] for i in np.flatnonzero(group == g)]
        if len(together) < 2:
            continue
        union = np.concatenate([members_of[k] for k in together])
        if traces_a_circle(points[union, :2]):
            out[union] = min(together)
    return out


def traces_a_circle(xy: np.ndarray) -> bool:
    """The (N, 2) points lie near one circle of a ring's size and cover most of it."""
    centre, radius = fit_circle(xy)
    if not MIN_RADIUS_M <= radius <= MAX_RADIUS_M:
        return False
    offsets = xy - centre
    residual = np.linalg.norm(offsets, axis=1) - radius
    if np.sqrt(np.mean(residual ** 2)) > MAX_RESIDUAL_M:
        return False
    return len(np.unique(sector_of(offsets))) >= MIN_SECTORS
