"""Pair features of crease-split parts (perception/part_pairs.py) and the crease judge's use
in merge_grounded_parts (perception/crease_judge.py)."""
import numpy as np
import pytest

from real2sim.config import PerceptionConfig
from real2sim.errors import ConfigError, ModelError
from real2sim.perception.crease_judge import CreaseJudge
from real2sim.perception.creases import crease_candidates, merge_grounded_parts
from real2sim.perception.part_pairs import FEATURE_NAMES, PartView, pair_features

F = {name: k for k, name in enumerate(FEATURE_NAMES)}


def box_points(lo, hi, n, rng):
    return rng.uniform(lo, hi, size=(n, 3))


def view_of(parts_points, parts_colors, boundary_edges):
    """A PartView of point blocks, one part each, with the given cross-part edges."""
    points = np.vstack(parts_points)
    parts = np.concatenate([np.full(len(p), k) for k, p in enumerate(parts_points)])
    colors = np.vstack([np.tile(c, (len(p), 1)) for p, c in zip(parts_points, parts_colors)])
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    return PartView(parts, points, colors, normals, np.asarray(boundary_edges),
                    np.arange(len(points)))


def test_side_by_side_parts_both_stand_and_neither_holds_the_other():
    rng = np.random.default_rng(0)
    left = box_points([-0.08, -0.03, 0.0], [0.0, 0.03, 0.05], 400, rng)
    right = box_points([0.0, -0.03, 0.0], [0.08, 0.03, 0.07], 600, rng)
    edges = [(k, 400 + k) for k in range(30)]
    view = view_of([left, right], [(0.8, 0.1, 0.1), (0.1, 0.2, 0.8)], edges)
    f = pair_features(view, np.array([[0, 1]]))[0]
    assert f[F["grounded_small"]] == 1 and f[F["grounded_large"]] == 1
    assert f[F["small_rests_on_large"]] == 0 and f[F["large_rests_on_small"]] == 0
    assert f[F["small_inside_large"]] < 0.2 and f[F["large_inside_small"]] < 0.2
    assert f[F["log_points_small"]] == pytest.approx(np.log10(400))
    assert f[F["log_boundary_edges"]] == pytest.approx(np.log10(31))
    assert f[F["rgb_distance"]] == pytest.approx(np.linalg.norm([0.7, -0.1, -0.7]), abs=1e-5)
    assert f[F["histogram_overlap"]] == 0  # no colour bin shared
    assert f[F["top_large_cm"]] > f[F["top_small_cm"]] + 1.0


def test_a_cups_inside_lies_in_its_outsides_footprint():
    rng = np.random.default_rng(1)
    angle = rng.uniform(0, 2 * np.pi, 800)
    outer = np.c_[0.04 * np.cos(angle), 0.04 * np.sin(angle), rng.uniform(0, 0.09, 800)]
    inner = box_points([-0.025, -0.025, 0.005], [0.025, 0.025, 0.09], 300, rng)
    view = view_of([outer, inner], [(0.9, 0.9, 0.9), (0.85, 0.85, 0.85)], [(0, 800)])
    f = pair_features(view, np.array([[0, 1]]))[0]
    assert f[F["small_inside_large"]] > 0.95
    assert f[F["large_inside_small"]] < 0.2
    assert f[F["histogram_overlap"]] == pytest.approx(1.0)


def test_no_pairs_give_an_empty_table():
    view = view_of([np.zeros((3, 3))], [(0.5, 0.5, 0.5)], np.zeros((0, 2), int))
    assert pair_features(view, np.zeros((0, 2), int)).shape == (0, len(FEATURE_NAMES))


def two_standing_parts_and_one_on_top():
    """Parts 0 and 1 stand side by side; part 2 lies on part 1 (a box on a box)."""
    rng = np.random.default_rng(2)
    blocks = [box_points([-0.08, -0.03, 0.0], [0.0, 0.03, 0.05], 200, rng),
              box_points([0.0, -0.03, 0.0], [0.08, 0.03, 0.05], 200, rng),
              box_points([0.01, -0.02, 0.05], [0.07, 0.02, 0.09], 200, rng)]
    points = np.vstack(blocks)
    parts = np.repeat([0, 1, 2], 200)
    edges = np.array([(5, 205), (6, 206), (210, 410), (211, 411)])
    return parts, points, edges


def test_the_rule_joins_standing_neighbours_and_keeps_a_box_on_a_box():
    parts, points, edges = two_standing_parts_and_one_on_top()
    _, pairs, join = crease_candidates(parts, points, edges)
    assert pairs.tolist() == [[0, 1], [1, 2]] and join.tolist() == [True, False]
    labels = merge_grounded_parts(parts, points, edges)
    assert labels[0] == labels[200] != labels[400]


def test_a_judge_keeps_splits_and_is_asked_only_about_the_rules_joins():
    parts, points, edges = two_standing_parts_and_one_on_top()
    asked = []

    def refuse(labelled, pairs):
        asked.append(pairs.tolist())
        return np.zeros(len(pairs), bool)

    labels = merge_grounded_parts(parts, points, edges, refuse)
    assert asked == [[[0, 1]]]
    assert len({labels[0], labels[200], labels[400]}) == 3


def tiny_judge(threshold=0.5):
    n = len(FEATURE_NAMES)
    w = np.zeros((n, 1))
    w[F["rgb_distance"], 0] = -10.0  # different colours: two objects
    return CreaseJudge(np.zeros(n), np.ones(n), [(w, np.array([2.0]))], threshold, step=7)


def test_judge_round_trips_through_its_file(tmp_path):
    judge = tiny_judge(0.35)
    x = np.random.default_rng(3).uniform(0, 1, (20, len(FEATURE_NAMES)))
    loaded = CreaseJudge.load(judge.save(tmp_path / "judge.npz"))
    np.testing.assert_allclose(loaded.probabilities(x), judge.probabilities(x), rtol=1e-6)
    assert loaded.threshold == pytest.approx(0.35) and loaded.step == 7


def test_judge_refuses_a_pair_of_different_colours():
    rng = np.random.default_rng(4)
    a, b = box_points([0, 0, 0], [0.05, 0.05, 0.05], 100, rng), \
        box_points([0.05, 0, 0], [0.1, 0.05, 0.05], 100, rng)
    same = view_of([a, b], [(0.5, 0.5, 0.5), (0.5, 0.5, 0.52)], [(0, 100)])
    other = view_of([a, b], [(0.5, 0.5, 0.5), (0.1, 0.5, 0.9)], [(0, 100)])
    assert tiny_judge()(same, np.array([[0, 1]])).tolist() == [True]
    assert tiny_judge()(other, np.array([[0, 1]])).tolist() == [False]


def test_judge_files_that_do_not_fit_are_one_clear_error(tmp_path):
    with pytest.raises(ModelError, match="real2sim train"):
        CreaseJudge.load(tmp_path / "missing.npz")
    path = tiny_judge().save(tmp_path / "judge.npz")
    with np.load(path) as data:
        arrays = dict(data)
    arrays["features"] = np.array("a,b")
    np.savez(tmp_path / "other.npz", **arrays)
    with pytest.raises(ModelError, match="other features"):
        CreaseJudge.load(tmp_path / "other.npz")


def test_unknown_crease_join_mode_is_refused(two_touching_boxes):
    from test_segment import segment
    with pytest.raises(ConfigError, match="crease_join"):
        segment(two_touching_boxes, cfg=PerceptionConfig(crease_join="magic"))


def test_slivers_join_their_main_neighbour_and_bridge_nothing():
    from real2sim.perception.creases import absorb_slivers
    # parts 0 and 2 are large; sliver 1 touches 0 by three edges and 2 by one; 3 and 4 are
    # slivers that only touch each other and 2
    parts = np.r_[np.zeros(50), np.ones(5), np.full(50, 2), np.full(4, 3), np.full(4, 4)]
    edges = np.array([(0, 50), (1, 51), (2, 52), (53, 60), (105, 109), (109, 60)])
    labels = absorb_slivers(parts.astype(int), edges, 30)
    assert labels[50] == labels[0] != labels[60]
    assert labels[105] == labels[109] == labels[60]
    assert len(np.unique(labels)) == 2


def step_scene(upper_rgb):
    """A 5 cm box against a 7 cm one, fronts 2 cm apart (a concave crease between them)."""
    from perception_scenes import Box, Scene
    return Scene(shapes=[Box((-0.04, 0.0), (0.08, 0.06, 0.05), 0.0, (0.8, 0.35, 0.2)),
                         Box((0.04, 0.01), (0.08, 0.04, 0.07), 0.0, upper_rgb)],
                 eye=(0.25, -0.4, 0.4), size=(320, 240), focal_px=290.0)


def test_shipped_judge_parts_touching_boxes_the_rule_joins():
    # RGB distance 0.27, chroma distance 0.1 (a darker shade of the same orange): under both
    # colour cuts (0.83, 0.6), so only the crease separates them
    from test_segment import best_iou, segment
    scene = step_scene((0.55, 0.25, 0.15))
    rule, _ = segment(scene, noise_m=0.001, cfg=PerceptionConfig(crease_join="rule"))
    learned, gt = segment(scene, noise_m=0.001, cfg=PerceptionConfig(crease_join="learned"))
    assert len(rule) == 1
    assert len(learned) == 2
    assert sorted(best_iou(m, gt)[0] for m in learned) == [1, 2]
    assert all(best_iou(m, gt)[1] > 0.85 for m in learned)


def test_shipped_judge_keeps_a_one_colour_step_whole():
    from test_segment import segment
    masks, _ = segment(step_scene((0.8, 0.35, 0.2)), noise_m=0.001,
                       cfg=PerceptionConfig(crease_join="learned"))
    assert len(masks) == 1


def test_a_cups_front_wall_and_its_inside_are_one_hollow_object():
    from real2sim.perception.part_pairs import hollow_pairs
    rng = np.random.default_rng(5)
    angle = rng.uniform(np.pi * 1.1, np.pi * 1.9, 600)  # the front half of the wall
    front = np.c_[0.04 * np.cos(angle), 0.04 * np.sin(angle), rng.uniform(0, 0.08, 600)]
    back = rng.uniform(np.pi * 0.1, np.pi * 0.9, 400)  # the inside: its far wall, seen over the rim
    inside = np.c_[0.036 * np.cos(back), 0.036 * np.sin(back), rng.uniform(0.01, 0.08, 400)]
    cup = view_of([front, inside], [(0.5, 0.1, 0.1), (0.45, 0.2, 0.2)], [(0, 600)])
    assert hollow_pairs(cup, np.array([[0, 1]])).tolist() == [True]
    left = box_points([-0.08, -0.03, 0.0], [0.0, 0.03, 0.08], 400, rng)
    right = box_points([0.0, -0.03, 0.0], [0.08, 0.03, 0.08], 400, rng)
    boxes = view_of([left, right], [(0.5, 0.1, 0.1), (0.45, 0.2, 0.2)], [(0, 400)])
    assert hollow_pairs(boxes, np.array([[0, 1]])).tolist() == [False]
    n = len(FEATURE_NAMES)
    refuse_all = CreaseJudge(np.zeros(n), np.ones(n), [(np.zeros((n, 1)), np.array([-10.0]))], 0.5)
    assert refuse_all(cup, np.array([[0, 1]])).tolist() == [True]
    assert refuse_all(boxes, np.array([[0, 1]])).tolist() == [False]
