"""Known-answer tests of the evaluation metrics (tiny sizes, seconds)."""
import numpy as np
import pytest
import trimesh

from real2sim.eval.boxes3d import (BoxMetricError, box_iou_3d, box_corners_table,
                                   refit_box_in_axes, symmetric_box_iou, upright_yaw_error_deg)
from real2sim.eval.metrics import (MetricError, adjusted_rand_index, chamfer_distance,
                                   directed_hausdorff_mean, inside_mesh, mask_iou, match_objects,
                                   sample_surface_points, volumetric_iou)
from real2sim.types import OrientedBox


def _rot_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def _box(center=(0.0, 0.0, 0.0), extents=(0.1, 0.1, 0.1), deg=0.0) -> OrientedBox:
    return OrientedBox(np.array(center, float), _rot_z(deg), np.array(extents, float))


# ---- reconstruction distances ------------------------------------------------------------
def test_perfect_reconstruction_scores_zero():
    mesh = trimesh.creation.box((0.1, 0.2, 0.05))
    points = sample_surface_points(mesh, 500, seed=0)
    assert directed_hausdorff_mean(points, mesh) == pytest.approx(0.0, abs=1e-7)
    assert directed_hausdorff_mean(points, points) == 0.0
    assert chamfer_distance(points, points) == 0.0


def test_dhd_of_concentric_spheres_is_radius_gap():
    r, d = 0.05, 0.01
    gt = sample_surface_points(trimesh.creation.icosphere(4, radius=r), 800, seed=1)
    pred = trimesh.creation.icosphere(4, radius=r + d)
    # The icosphere's facets sit slightly inside the true sphere: tolerance 5 % of d.
    assert directed_hausdorff_mean(gt, pred) == pytest.approx(d, rel=0.05)
    pred_points = sample_surface_points(pred, 4000, seed=2)
    assert directed_hausdorff_mean(gt, pred_points) == pytest.approx(d, rel=0.15)


def test_dhd_is_directed_and_chamfer_is_not():
    small = np.array([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0]])
    both = np.vstack([small, [[1.0, 0.0, 0.0], [1.0, 0.1, 0.0]]])  # imagined surface 1 m off
    # Extra predicted points cost nothing for DHD; chamfer adds their mean distance 0.5.
    assert directed_hausdorff_mean(small, both) == 0.0
    assert directed_hausdorff_mean(both, small) == pytest.approx(0.5)
    assert chamfer_distance(small, both) == pytest.approx(0.5)
    assert chamfer_distance(both, small) == pytest.approx(0.5)


def test_distance_inputs_are_checked():
    with pytest.raises(MetricError, match=r"\(N, 3\)"):
        chamfer_distance(np.zeros((0, 3)), np.zeros((4, 3)))
    with pytest.raises(MetricError, match="non-finite"):
        directed_hausdorff_mean(np.full((2, 3), np.nan), np.zeros((4, 3)))


# ---- volumetric IoU ----------------------------------------------------------------------
def test_volumetric_iou_perfect_and_shifted():
    mesh = trimesh.creation.box((0.1, 0.1, 0.1))
    assert volumetric_iou(mesh, mesh, n_samples=2000, seed=0) == 1.0
    shifted = mesh.copy().apply_translation([0.05, 0.0, 0.0])
    assert volumetric_iou(mesh, shifted, n_samples=20000, seed=0) == pytest.approx(1 / 3,
                                                                                   abs=0.02)


def test_volumetric_iou_of_parts_is_their_union():
    # Two convex halves as collision parts of one box: same solid as the box.
    half_a = trimesh.creation.box((0.05, 0.1, 0.1)).apply_translation([-0.025, 0.0, 0.0])
    half_b = trimesh.creation.box((0.05, 0.1, 0.1)).apply_translation([0.025, 0.0, 0.0])
    whole = trimesh.creation.box((0.1, 0.1, 0.1))
    assert volumetric_iou([half_a, half_b], whole, n_samples=4000, seed=3) == 1.0
    assert volumetric_iou([half_a], whole, n_samples=20000, seed=3) == pytest.approx(0.5,
                                                                                     abs=0.02)


def test_inside_mesh_non_convex_uses_ray_test():
    ring = trimesh.creation.annulus(r_min=0.02, r_max=0.05, height=0.02)
    points = np.array([[0.0, 0.0, 0.0], [0.035, 0.0, 0.0], [0.1, 0.0, 0.0]])
    assert inside_mesh(points, ring).tolist() == [False, True, False]
    # Treated as convex, the hole fills in: that is why the default checks convexity.
    assert inside_mesh(points, ring, convex_parts=True).tolist() == [True, True, False]


# ---- oriented boxes ----------------------------------------------------------------------
def test_box_iou_known_answers():
    a = _box(extents=(0.2, 0.1, 0.1))
    assert box_iou_3d(a, a) == pytest.approx(1.0)
    # shifted by half its width along x: overlap 1/2, union 3/2
    assert box_iou_3d(a, _box(center=(0.1, 0.0, 0.0), extents=(0.2, 0.1, 0.1))) == \
        pytest.approx(1 / 3)
    # scaled by 2 in one axis about the same centre
    assert box_iou_3d(a, _box(extents=(0.2, 0.2, 0.1))) == pytest.approx(0.5)
    # disjoint and touching boxes
    assert box_iou_3d(a, _box(center=(1.0, 0.0, 0.0))) == 0.0
    assert box_iou_3d(a, _box(center=(0.15, 0.0, 0.0))) == pytest.approx(0.0, abs=1e-9)


def test_box_iou_rotated_square_matches_octagon_area():
    # A unit-height square rotated 45 deg about z over itself: the overlap is a regular octagon.
    side = 0.1
    a, b = _box(extents=(side, side, side)), _box(extents=(side, side, side), deg=45.0)
    octagon = 2 * (np.sqrt(2) - 1) * side ** 2  # area of the octagon inscribed in the square
    expected = octagon / (2 * side ** 2 - octagon)
    assert box_iou_3d(a, b) == pytest.approx(expected, rel=1e-6)
    assert box_iou_3d(b, a) == pytest.approx(expected, rel=1e-6)


def test_box_iou_rejects_bad_boxes():
    with pytest.raises(BoxMetricError, match="extents"):
        box_iou_3d(_box(extents=(0.1, 0.0, 0.1)), _box())
    bad = OrientedBox(np.zeros(3), np.eye(3) * 2.0, np.full(3, 0.1))
    with pytest.raises(BoxMetricError, match="orthonormal"):
        box_iou_3d(bad, _box())


def test_symmetric_rule_forgives_spin_about_cylinder_axis():
    cylinder = trimesh.creation.cylinder(radius=0.04, height=0.12, sections=64)
    points = np.asarray(cylinder.vertices)
    gt = refit_box_in_axes(points, np.eye(3))
    spun = refit_box_in_axes(points, _rot_z(30.0))  # the same cylinder, box spun 30 deg
    assert box_iou_3d(spun, gt) < 0.9
    assert symmetric_box_iou(spun, gt, pred_points=points) == pytest.approx(1.0, abs=1e-3)
    assert symmetric_box_iou(spun, gt, gt_points=points) == pytest.approx(1.0, abs=1e-3)


def test_symmetric_rule_with_corners_still_penalises_wrong_orientation():
    gt = _box(extents=(0.2, 0.1, 0.05))
    wrong = _box(extents=(0.2, 0.1, 0.05), deg=30.0)
    plain = box_iou_3d(wrong, gt)
    assert plain < 0.8
    assert symmetric_box_iou(wrong, gt) == pytest.approx(plain)
    # A 180 deg turn of a box is the same box: scores 1 either way.
    assert symmetric_box_iou(_box(extents=(0.2, 0.1, 0.05), deg=180.0), gt) == \
        pytest.approx(1.0)


def test_refit_box_holds_all_points():
    corners = box_corners_table(_box(center=(0.3, -0.1, 0.05), extents=(0.2, 0.1, 0.05),
                                     deg=20.0))
    refit = refit_box_in_axes(corners, np.eye(3))
    local = (corners - refit.center) @ refit.rotation
    assert (np.abs(local) <= refit.extents / 2 + 1e-12).all()


# ---- thresholds, matching, segmentation --------------------------------------------------
def test_hungarian_recovers_a_permutation():
    rng = np.random.default_rng(0)
    perm = rng.permutation(6)
    centres = rng.uniform(-0.5, 0.5, size=(6, 3))
    pred = centres[perm] + 0.001
    cost = np.linalg.norm(pred[:, None] - centres[None], axis=2)  # (P, G)
    match = match_objects(cost)
    assert match.gt_for_pred() == {p: int(perm[p]) for p in range(6)}
    assert match.precision == 1.0 and match.recall == 1.0


def test_matching_gate_and_unequal_counts():
    iou = np.array([[0.9, 0.0, 0.0],
                    [0.0, 0.2, 0.0]])  # 2 predictions, 3 gt objects
    match = match_objects(1.0 - iou, max_cost=1.0 - 0.25)
    assert match.pairs.tolist() == [[0, 0]]
    assert match.precision == 0.5 and match.recall == pytest.approx(1 / 3)
    blocked = match_objects(np.array([[np.inf, 1.0], [2.0, np.inf]]))
    assert blocked.pred_for_gt() == {0: 1, 1: 0}
    empty = match_objects(np.zeros((0, 2)))
    assert empty.recall == 0.0 and np.isnan(empty.precision)


def test_mask_iou():
    a = np.zeros((4, 4), bool)
    a[:2] = True
    b = np.zeros((4, 4), bool)
    b[1:3] = True
    assert mask_iou(a, a) == 1.0 and mask_iou(a, b) == pytest.approx(1 / 3)
    assert mask_iou(np.zeros((2, 2)), np.zeros((2, 2))) == 1.0
    with pytest.raises(MetricError, match="shapes"):
        mask_iou(a, np.zeros((2, 2)))


def test_adjusted_rand_index_known_values():
    labels = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2])
    assert adjusted_rand_index(labels, labels) == pytest.approx(1.0)
    relabelled = np.array([7, 3, 5])[labels]
    assert adjusted_rand_index(labels, relabelled) == pytest.approx(1.0)
    # A hand-computed case: true [0 0 1 1], pred [0 0 0 1]:
    # index 1, sums 2 and 3, expected 2*3/6 = 1, max 2.5 -> ARI 0.
    assert adjusted_rand_index([0, 0, 1, 1], [0, 0, 0, 1]) == pytest.approx(0.0)
    # true [0 0 1 1 2 2], pred [0 0 1 1 1 1]: index 3, sums 3 and 7, expected 21/15.
    assert adjusted_rand_index([0, 0, 1, 1, 2, 2], [0, 0, 1, 1, 1, 1]) == \
        pytest.approx((3 - 21 / 15) / (5 - 21 / 15))
    rng = np.random.default_rng(0)
    random_true, random_pred = rng.integers(0, 4, 4000), rng.integers(0, 4, 4000)
    assert abs(adjusted_rand_index(random_true, random_pred)) < 0.02
    assert adjusted_rand_index(np.zeros((3, 3)), np.ones((3, 3))) == 1.0


def test_box_iou_agrees_with_sampling_for_random_boxes():
    rng = np.random.default_rng(5)
    for _ in range(5):
        boxes = []
        for _ in range(2):
            q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            boxes.append(OrientedBox(rng.uniform(-0.03, 0.03, 3), q * np.sign(np.linalg.det(q)),
                                     rng.uniform(0.05, 0.15, 3)))
        meshes = [trimesh.creation.box(b.extents, transform=b.table_from_box()) for b in boxes]
        sampled = volumetric_iou(meshes[0], meshes[1], n_samples=20000, seed=1)
        assert box_iou_3d(*boxes) == pytest.approx(sampled, abs=0.03)


def test_upright_yaw_error_is_the_turn_of_the_footprint_modulo_its_symmetry():
    gt = _box(extents=(0.2, 0.1, 0.05))
    def turned(deg):
        return upright_yaw_error_deg(_box(extents=(0.2, 0.1, 0.05), deg=deg), gt)

    assert turned(7.0) == pytest.approx(7.0)
    # a rectangle turned 180 deg is the same box; 100 deg is 80 deg off
    assert turned(180.0) == pytest.approx(0.0, abs=1e-6)
    assert turned(100.0) == pytest.approx(80.0)
    # the predicted box's axes may be listed in another order: its longer edge counts
    swapped = _box(extents=(0.1, 0.2, 0.05), deg=93.0)
    assert upright_yaw_error_deg(swapped, gt) == pytest.approx(3.0)
    # no yaw for a square footprint or a box that is not upright
    assert upright_yaw_error_deg(gt, _box(extents=(0.1, 0.11, 0.05))) is None
    tilted = OrientedBox(np.zeros(3), np.array([[1.0, 0, 0], [0, np.cos(0.3), -np.sin(0.3)],
                                                [0, np.sin(0.3), np.cos(0.3)]]),
                         np.array([0.2, 0.1, 0.05]))
    assert upright_yaw_error_deg(tilted, gt) is None
