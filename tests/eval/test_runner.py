"""The evaluation runner on a tiny data set written here (one scene, one box, one ray-cast
view) with injected build functions: a perfect build scores perfectly, a shifted one worse."""
import json
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from PIL import Image

from real2sim.errors import ConfigError, PerceptionError
from real2sim.eval.boxes3d import refit_box_in_axes
from real2sim.eval.report import compare_rows, format_markdown_table, read_eval_json
from real2sim.eval.runner import evaluate_dataset, transform_box
from real2sim.eval.score import EvalConfig
from real2sim.synth.dataset import load_dataset
from real2sim.types import (MassProperties, ObjectEstimate, ObjectGeometry, OccupancyGrid,
                            PerceptionResult, StabilityReport, TablePlane)
from real2sim_cli.render_eval import print_report  # the CLI draws the tables

W, H, F = 48, 36, 45.0
BOX_EXTENTS = np.array([0.08, 0.06, 0.10])
EVAL = EvalConfig(surface_samples=600, volume_samples=4000)


def _rot_z(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def _gt_from_object():
    t = np.eye(4)
    t[:3, :3] = _rot_z(20.0)
    t[:3, 3] = [0.01, 0.02, BOX_EXTENTS[2] / 2]
    return t


def _gt_from_cam():
    eye = np.array([0.0, -0.35, 0.35])
    z = -eye / np.linalg.norm(eye)
    x = np.array([1.0, 0.0, 0.0])
    t = np.eye(4)
    t[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    t[:3, 3] = eye
    return t


def _ray_cast(gt_from_cam, gt_from_object):
    """Depth (H, W) metres and masks (H, W) of the box on the plane z = 0 (slab test)."""
    v, u = np.mgrid[0:H, 0:W]
    dirs_cam = np.stack([(u - (W - 1) / 2) / F, (v - (H - 1) / 2) / F, np.ones_like(u, float)],
                        axis=-1).reshape(-1, 3)  # (H*W, 3), z = 1 so t is the depth
    dirs = dirs_cam @ gt_from_cam[:3, :3].T
    origin = gt_from_cam[:3, 3]
    t_plane = -origin[2] / dirs[:, 2]
    rot, trans = gt_from_object[:3, :3], gt_from_object[:3, 3]
    o_obj, d_obj = rot.T @ (origin - trans), dirs @ rot  # ray in the object frame
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-BOX_EXTENTS / 2 - o_obj) / d_obj
        t2 = (BOX_EXTENTS / 2 - o_obj) / d_obj
    t_near = np.minimum(t1, t2).max(axis=1)
    t_far = np.maximum(t1, t2).min(axis=1)
    hit_box = (t_near <= t_far) & (t_near > 0)
    depth = np.where(hit_box, t_near, t_plane)
    return depth.reshape(H, W), hit_box.reshape(H, W)


def _write_dataset(root):
    (root / "scene_00000" / "meshes").mkdir(parents=True)
    (root / "dataset.json").write_text(json.dumps(
        {"format": "real2sim-synth", "version": 2, "seed": 0, "scenes": 1, "views": 1,
         "config": {}}))
    trimesh.creation.box(BOX_EXTENTS).export(root / "scene_00000" / "meshes" / "object_00.obj")
    (root / "scene_00000" / "scene.json").write_text(json.dumps({
        "objects": [{"name": "object_00", "kind": "box", "mesh": "meshes/object_00.obj",
                     "world_from_object": _gt_from_object().tolist(), "symmetry": "none",
                     "color": [200, 40, 40]}],
        "table": {"size": [1.0, 1.0, 0.04], "top_z": 0.0}}))
    view = root / "scene_00000" / "view_00"
    view.mkdir()
    depth, hit = _ray_cast(_gt_from_cam(), _gt_from_object())
    Image.fromarray(np.round(depth * 1000).astype(np.uint16)).save(view / "depth.png")
    color = np.where(hit[..., None], [200, 40, 40], [120, 120, 120]).astype(np.uint8)
    Image.fromarray(color).save(view / "color.png")
    Image.fromarray(hit.astype(np.uint8)).save(view / "masks.png")
    (view / "camera.json").write_text(json.dumps({
        "fx": F, "fy": F, "cx": (W - 1) / 2, "cy": (H - 1) / 2, "width": W, "height": H,
        "depth_scale": 0.001, "world_from_camera": _gt_from_cam().tolist()}))
    return root


def _fit_upright_box(points_table, upright=True):
    """Test stand-in for perception's fitter: yaw search for the smallest footprint."""
    assert upright
    boxes = [refit_box_in_axes(points_table, _rot_z(d)) for d in np.arange(0.0, 90.0, 0.5)]
    return min(boxes, key=lambda b: b.volume())


def _pred_table_from_cam():
    """The build's own table frame: differs from the gt table frame by a turn and a shift."""
    gt_from_pred = np.eye(4)
    gt_from_pred[:3, :3] = _rot_z(-35.0)
    gt_from_pred[:3, 3] = [0.05, -0.02, 0.0]
    return np.linalg.inv(gt_from_pred) @ _gt_from_cam()


def _make_build_fn(data_dir, shift_gt=(0.0, 0.0, 0.0), label_roll=0, calls=None):
    scene = load_dataset(data_dir).load_scene(0)
    gt_mesh = scene.objects[0].mesh_world()
    masks = scene.views[0].masks

    def build_fn(frame, cfg):
        if calls is not None:
            calls.append(cfg.backend)
        assert frame.scene_from_cam is None  # the build must not see the gt extrinsics
        pred_from_gt = _pred_table_from_cam() @ np.linalg.inv(_gt_from_cam())
        box_gt = _fit_upright_box(gt_mesh.vertices)
        visual = gt_mesh.copy().apply_transform(np.linalg.inv(box_gt.table_from_box()))
        box_gt.center = box_gt.center + np.asarray(shift_gt)  # the mesh moves with its body
        box_pred = transform_box(box_gt, pred_from_gt)
        estimate = ObjectEstimate(
            points_table=np.zeros((1, 3)), colors=np.zeros((1, 3)), pixel_indices=np.zeros(1, int),
            box=box_pred, grid=OccupancyGrid(np.zeros((1, 1, 1), np.float32), np.zeros(3), 0.01))
        labels = np.roll(masks, label_roll, axis=1).astype(np.int32)
        labels[frame.depth_m == 0] = -1
        table = TablePlane(_pred_table_from_cam(), (-0.5, 0.5, -0.5, 0.5), np.zeros(4), 100)
        geometry = ObjectGeometry(visual=visual, collision_parts=[visual.convex_hull],
                                  mass=MassProperties(0.1, 1e-4, np.zeros(3), np.eye(3)))
        obj = SimpleNamespace(name="object_00", table_from_body=box_pred.table_from_box(),
                              geometry=geometry, flags=[])
        stability = StabilityReport(True, 2.0, {"object_00": 0.001}, {"object_00": 0.2}, 0.0,
                                    [], False, {})
        return SimpleNamespace(perception=PerceptionResult(table, [estimate], labels),
                               objects=[obj], stability=stability,
                               timings_s={"perception": 0.5, "geometry": 0.25})
    return build_fn


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return _write_dataset(tmp_path_factory.mktemp("eval") / "tiny")


def test_fake_view_is_sane(data_dir):
    view = load_dataset(data_dir).load_scene(0).views[0]
    assert 20 < view.masks.sum() < 0.5 * W * H  # the box is seen, the table around it
    assert view.depth_m.min() > 0.3


def test_the_evaluated_frame_is_the_frame_a_build_from_the_files_sees(data_dir):
    from real2sim.config import InputConfig
    from real2sim.eval.runner import frame_from_view
    from real2sim.io.frame import load_frame

    view = load_dataset(data_dir).load_scene(0).views[0]
    # A range that cuts the far table off, so clipping must happen the same way in both.
    cfg = InputConfig(max_depth_m=float(np.percentile(view.depth_m, 50)))
    evaluated = frame_from_view(view, cfg)
    built = load_frame(view.color_path, view.depth_path, str(view.camera_path), None, cfg)
    assert (evaluated.depth_m == 0).any()
    assert np.array_equal(evaluated.depth_m, built.depth_m)
    assert np.array_equal(evaluated.color, built.color)
    assert evaluated.intrinsics == built.intrinsics
    assert view.depth_m.max() > cfg.max_depth_m  # the view itself is left as read


def test_perfect_build_scores_perfectly(data_dir, tmp_path):
    out = tmp_path / "eval.json"
    result = evaluate_dataset(data_dir, ["perfect"], out_json=out, build_fn=_make_build_fn(data_dir),
                              fit_box=_fit_upright_box, eval_cfg=EVAL)
    s = result["backends"]["perfect"]["summary"]
    assert s["dhd_m"] == pytest.approx(0.0, abs=1e-6)
    assert s["chamfer_m"] == pytest.approx(0.0, abs=1e-6)
    assert s["box_iou"] == pytest.approx(1.0, abs=1e-6)
    assert s["volumetric_iou"] == 1.0
    assert s["miou@0.3"] == s["miou@0.5"] == s["miou@0.7"] == 1.0
    assert s["precision"] == s["recall"] == 1.0
    assert s["mask_iou"] == 1.0 and s["ari"] == 1.0 and s["fg_ari"] == 1.0
    assert s["physics_pass_rate"] == 1.0 and s["n_failed"] == 0
    assert s["stage_seconds"] == {"geometry": 0.25, "perception": 0.5}
    assert read_eval_json(out)["backends"]["perfect"]["summary"] == s


def test_shifted_build_scores_worse(data_dir):
    perfect = _make_build_fn(data_dir)
    shifted = _make_build_fn(data_dir, shift_gt=(0.03, 0.0, 0.0), label_roll=2)
    calls = []

    def build_fn(frame, cfg):
        calls.append(cfg.backend)
        return (perfect if cfg.backend == "perfect" else shifted)(frame, cfg)

    result = evaluate_dataset(data_dir, ["perfect", "shifted"], build_fn=build_fn,
                              fit_box=_fit_upright_box, eval_cfg=EVAL)
    assert calls == ["perfect", "shifted"]
    good = result["backends"]["perfect"]["summary"]
    bad = result["backends"]["shifted"]["summary"]
    assert bad["dhd_m"] > 0.005 and bad["chamfer_m"] > bad["dhd_m"]
    # 3 cm along the gt box's ~8 cm side at 20 deg: box IoU well below 1, still matched.
    assert 0.3 < bad["box_iou"] < 0.8 and bad["recall"] == 1.0
    assert bad["volumetric_iou"] == pytest.approx(bad["box_iou"], abs=0.05)
    assert bad["miou@0.7"] == 0.0 and good["miou@0.7"] == 1.0
    assert bad["mask_iou"] < 1.0 and bad["fg_ari"] < 1.0
    table = format_markdown_table(result)
    assert "| perfect |" in table and "| shifted |" in table
    assert [row["backend"] for row in compare_rows(result)] == ["perfect", "shifted"]
    assert "**pose (cf. paper Table III)**" in table and "mIoU(0.7)" in table


def test_far_prediction_is_not_matched_and_failed_build_is_counted(data_dir):
    far = _make_build_fn(data_dir, shift_gt=(0.3, 0.0, 0.0))

    def failing(frame, cfg):
        raise PerceptionError("no object found on the table")

    result = evaluate_dataset(data_dir, ["far"], build_fn=far, fit_box=_fit_upright_box,
                              eval_cfg=EVAL)
    s = result["backends"]["far"]["summary"]
    assert s["precision"] == 0.0 and s["recall"] == 0.0 and s["miou@0.3"] == 0.0
    result = evaluate_dataset(data_dir, ["broken"], build_fn=failing, fit_box=_fit_upright_box,
                              eval_cfg=EVAL)
    s = result["backends"]["broken"]["summary"]
    assert s["n_failed"] == 1 and s["recall"] == 0.0 and s["physics_pass_rate"] == 0.0
    assert s["dhd_m"] is None
    scene = result["backends"]["broken"]["scenes"][0]
    assert "PerceptionError" in scene["error"]


def test_runner_argument_errors(data_dir):
    with pytest.raises(ConfigError, match="view 3"):
        evaluate_dataset(data_dir, ["x"], view=3, build_fn=_make_build_fn(data_dir),
                         fit_box=_fit_upright_box, eval_cfg=EVAL)
    with pytest.raises(ConfigError, match="no backend"):
        evaluate_dataset(data_dir, [], build_fn=_make_build_fn(data_dir), fit_box=_fit_upright_box)


def test_print_report_and_progress(data_dir):
    from rich.console import Console
    seen = []
    result = evaluate_dataset(data_dir, ["perfect", "again"], build_fn=_make_build_fn(data_dir),
                              fit_box=_fit_upright_box, eval_cfg=EVAL,
                              progress=lambda done, total: seen.append((done, total)))
    assert seen == [(1, 2), (2, 2)]
    console = Console(record=True, width=100)
    print_report(result, console)
    text = console.export_text()
    assert "perfect: per scene" in text and "scene_00000" in text
    assert "mIoU(0.5)" in text and "perception" in text
    console = Console(record=True, width=200)
    print_report(result, console, compare=True)
    text = console.export_text()
    assert "again" in text and "mIoU(0.7)" in text and "per scene" not in text


def test_layout_filter_and_groups(data_dir):
    result = evaluate_dataset(data_dir, ["perfect"], build_fn=_make_build_fn(data_dir),
                              fit_box=_fit_upright_box, eval_cfg=EVAL, layouts=["sparse"])
    groups = result["backends"]["perfect"]["groups"]
    assert list(groups["layout"]) == ["sparse"] and list(groups["split"]) == ["train"]
    assert groups["layout"]["sparse"]["recall"] == 1.0
    with pytest.raises(ConfigError, match="no scene of layout clutter"):
        evaluate_dataset(data_dir, ["perfect"], build_fn=_make_build_fn(data_dir),
                         fit_box=_fit_upright_box, eval_cfg=EVAL, layouts=["clutter"])
    with pytest.raises(ConfigError, match="valid: sparse, clutter"):
        evaluate_dataset(data_dir, ["perfect"], build_fn=_make_build_fn(data_dir),
                         fit_box=_fit_upright_box, eval_cfg=EVAL, layouts=["piles"])
