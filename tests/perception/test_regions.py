"""Regions joined by the share of kept edges between them and components split at leaks
(perception/regions.py), and the hollow-inside join that needs one colour
(segment.merge_hollow_insides)."""
import numpy as np

from real2sim.perception.regions import REGION_MIN_POINTS, join_regions, split_leaks
from real2sim.perception.segment import merge_hollow_insides


def _strip_graph(widths: list[int], height: int = 10):
    """Regions side by side on a pixel grid, each `width` columns wide: (N,) region labels
    and the horizontal and vertical grid edges (E, 2); row-major point ids."""
    cols = sum(widths)
    ids = np.arange(height * cols).reshape(height, cols)
    regions = np.repeat(np.arange(len(widths)), widths)[None, :].repeat(height, 0).reshape(-1)
    edges = np.concatenate([np.c_[ids[:, :-1].ravel(), ids[:, 1:].ravel()],
                            np.c_[ids[:-1].ravel(), ids[1:].ravel()]])
    return regions, edges


def test_a_few_kept_edges_do_not_join_two_regions_but_most_do():
    regions, edges = _strip_graph([6, 6, 6])  # A | B | C, 60 points each
    a, b = regions[edges[:, 0]], regions[edges[:, 1]]
    kept = a == b
    ab = np.flatnonzero((a == 0) & (b == 1))
    bc = np.flatnonzero((a == 1) & (b == 2))
    kept[ab[:2]] = True  # a leak: 2 of the 10 edges between A and B pass the edge test
    kept[bc[:8]] = True  # a printed edge: 8 of the 10 between B and C pass
    labels = join_regions(regions, edges, kept)
    assert labels[0] != labels[60] and labels[60] == labels[120]
    assert len(np.unique(labels)) == 2


def test_a_sliver_between_two_regions_joins_one_and_bridges_nothing():
    regions, edges = _strip_graph([5, 1, 5])  # A | sliver (10 points) | B
    assert 10 < REGION_MIN_POINTS
    a, b = regions[edges[:, 0]], regions[edges[:, 1]]
    kept = (a == b) | (a == 1) | (b == 1)  # the sliver is kept to both sides
    labels = join_regions(regions, edges, kept)
    assert labels[0] != labels[10] and len(np.unique(labels)) == 2
    assert labels[5] in (labels[0], labels[10])


def test_a_component_is_split_only_between_object_sized_groups():
    regions, edges = _strip_graph([6, 1, 6])  # A (60) | sliver (10) | B (60)
    a, b = regions[edges[:, 0]], regions[edges[:, 1]]
    kept = (a == b) | ((a == 0) & (b == 1)) | ((a == 1) & (b == 0))  # sliver kept to A only
    kept[np.flatnonzero((a == 1) & (b == 2))[:1]] = True  # and one leak edge to B
    component = np.zeros(len(regions), int)  # the ordinary test joined all three
    labels = split_leaks(component, regions, edges, kept, lambda idx: len(idx) >= 40)
    assert len(np.unique(labels)) == 2
    assert labels[0] == labels[6] != labels[7]  # the sliver went with A
    # one object-sized group and a speck: the component stays whole
    labels = split_leaks(component, np.where(regions == 2, 0, regions), edges, kept,
                         lambda idx: len(idx) >= 40)
    assert len(np.unique(labels)) == 1


def test_a_hollow_inside_joins_its_outside_only_in_the_same_colour():
    rng = np.random.default_rng(0)
    outside = np.c_[rng.uniform(-0.05, 0.05, 200), rng.uniform(-0.05, -0.04, 200),
                    rng.uniform(0.0, 0.06, 200)]
    inside = np.c_[rng.uniform(-0.05, 0.05, 200), rng.uniform(-0.035, 0.03, 200),
                   rng.uniform(0.02, 0.06, 200)]
    pts = np.vstack([outside, inside])
    comps = [np.arange(200), np.arange(200, 400)]
    green = np.tile([0.2, 0.6, 0.2], (400, 1))
    shaded = green.copy()
    shaded[200:] *= 0.6  # the inside darker: the same chromaticity
    grey_on_yellow = green.copy()
    grey_on_yellow[:200], grey_on_yellow[200:] = (0.8, 0.7, 0.1), (0.5, 0.5, 0.5)
    for cols, joined in ((shaded, True), (grey_on_yellow, False)):
        out = merge_hollow_insides([c.copy() for c in comps], [None, None],
                                   [[], ["contact_hidden"]], np.zeros((2, 2), bool), pts, cols)
        assert (len(out[0]) == 1) == joined
