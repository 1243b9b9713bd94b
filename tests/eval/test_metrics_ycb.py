"""Metrics on scanned YCB meshes (../shared/data/meshes; skipped when absent)."""
import numpy as np
import pytest
import trimesh

from real2sim.eval.boxes3d import box_iou_3d, symmetric_box_iou
from real2sim.eval.metrics import directed_hausdorff_mean, sample_surface_points, volumetric_iou
from real2sim.perception.boxes import fit_min_volume_box


def _load(shared_data_dir, name):
    path = shared_data_dir / "meshes" / f"{name}.obj"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    return trimesh.load(path, force="mesh")


def _rot_z(deg):
    return trimesh.transformations.rotation_matrix(np.radians(deg), [0, 0, 1])


def test_ycb_self_scores_and_offset(shared_data_dir):
    mesh = _load(shared_data_dir, "003_cracker_box")
    points = sample_surface_points(mesh, 500, seed=0)
    assert directed_hausdorff_mean(points, mesh) == pytest.approx(0.0, abs=1e-7)
    moved = mesh.copy().apply_translation([0.005, 0.0, 0.0])
    # Moving a box-like scan 5 mm sideways: mean distance between 0 and 5 mm.
    assert 0.0005 < directed_hausdorff_mean(points, moved) < 0.005
    hull = mesh.convex_hull  # a nearly convex scan: its hull is almost the same solid
    assert volumetric_iou([hull], hull, n_samples=3000, seed=0) == 1.0


def test_ycb_can_box_spun_about_its_axis(shared_data_dir):
    can = _load(shared_data_dir, "005_tomato_soup_can")
    points_table = np.asarray(can.vertices)
    gt = fit_min_volume_box(points_table, upright=True)
    spun_points = trimesh.transform_points(points_table, _rot_z(30.0))
    spun = fit_min_volume_box(spun_points, upright=True)
    # The spun can occupies nearly the same volume (the scan's axis is off the origin by ~2 mm);
    # the plain IoU of the spun box says it is wrong, the symmetric rule with points does not.
    assert box_iou_3d(spun, gt) < 0.8
    assert symmetric_box_iou(spun, gt, pred_points=spun_points, gt_points=points_table) > 0.9
    assert box_iou_3d(gt, gt) == pytest.approx(1.0)


def test_ycb_volumetric_iou_of_scan_and_its_hull(shared_data_dir):
    mesh = _load(shared_data_dir, "003_cracker_box")
    assert mesh.is_watertight
    # The cracker box scan fills ~86 % of its bounding box and almost all of its hull.
    iou = volumetric_iou([mesh.convex_hull], mesh, n_samples=20000, seed=0)
    assert iou == pytest.approx(mesh.volume / mesh.convex_hull.volume, abs=0.01)
