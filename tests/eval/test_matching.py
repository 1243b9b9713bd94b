"""Object matching by latent similarity (paper Table II) on a tiny data set written here, with
an injected perception: perfect latents match perfectly, swapped latents never, the mask-IoU
assignment finds permuted, shifted and spurious predictions, and the CLI refuses backends
without latents."""
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image
from rich.console import Console

from real2sim.config import BuildConfig
from real2sim.errors import ConfigError, PerceptionError
from real2sim.eval.matching import (assign_predictions_to_gt, describe_baseline,
                                    evaluate_object_matching, match_by_similarity,
                                    similarity_matrix, standardise)
from real2sim.types import ObjectEstimate, OccupancyGrid, OrientedBox, PerceptionResult, TablePlane
from real2sim_cli.render_eval import print_matching_report  # the CLI draws the report

H, W = 24, 32
# gt object g -> (row0, row1, col0, col1) of its mask in each view
RECTS = {
    0: [(2, 8, 2, 9), (3, 9, 20, 27), (14, 21, 10, 17)],
    1: [(15, 22, 3, 10), (2, 8, 4, 11), (4, 10, 21, 29)],
}
COLOURS = [(0.9, 0.1, 0.1), (0.1, 0.8, 0.2), (0.2, 0.2, 0.9)]
EXTENTS = [(0.05, 0.05, 0.05), (0.12, 0.04, 0.08), (0.2, 0.1, 0.03)]


def _write_scene(root: Path, scene_id: str, n_views: int) -> None:
    scene = root / scene_id
    (scene / "meshes").mkdir(parents=True)
    objects = []
    for g in range(3):
        trimesh.creation.box(EXTENTS[g]).export(scene / "meshes" / f"object_{g:02d}.obj")
        objects.append({"name": f"object_{g:02d}", "kind": "box",
                        "mesh": f"meshes/object_{g:02d}.obj",
                        "world_from_object": np.eye(4).tolist(), "symmetry": "none",
                        "color": [int(255 * c) for c in COLOURS[g]]})
    (scene / "scene.json").write_text(json.dumps(
        {"objects": objects, "table": {"size": [1.0, 1.0, 0.04], "top_z": 0.0}}))
    for v in range(n_views):
        view = scene / f"view_{v:02d}"
        view.mkdir()
        masks = np.zeros((H, W), np.uint8)
        for g, (r0, r1, c0, c1) in enumerate(RECTS[v]):
            masks[r0:r1, c0:c1] = g + 1
        # the colour's value names the view, so the fake perception knows which one it sees
        Image.fromarray(np.full((H, W, 3), 10 * (v + 1), np.uint8)).save(view / "color.png")
        Image.fromarray(np.full((H, W), 600, np.uint16)).save(view / "depth.png")
        Image.fromarray(masks).save(view / "masks.png")
        (view / "camera.json").write_text(json.dumps(
            {"fx": 30.0, "fy": 30.0, "cx": (W - 1) / 2, "cy": (H - 1) / 2, "width": W,
             "height": H, "depth_scale": 0.001, "world_from_camera": np.eye(4).tolist()}))


@pytest.fixture
def data_dir(tmp_path):
    root = tmp_path / "data"
    root.mkdir()
    _write_scene(root, "scene_00000", 2)
    _write_scene(root, "scene_00001", 1)  # one view only: not countable
    (root / "dataset.json").write_text(json.dumps(
        {"format": "real2sim-synth", "version": 2, "seed": 0, "scenes": 2, "views": 2,
         "config": {}}))
    return root


def _estimate(gt: int, latent) -> ObjectEstimate:
    colors = np.tile(np.asarray(COLOURS[gt]), (10, 1))
    box = OrientedBox(np.zeros(3), np.eye(3), np.asarray(EXTENTS[gt])[[2, 0, 1]])
    grid = OccupancyGrid(np.zeros((2, 2, 2), np.float32), np.zeros(3), 0.01)
    return ObjectEstimate(np.zeros((10, 3)), colors, np.arange(10), box, grid,
                          latent=None if latent is None else np.asarray(latent, np.float32))


def _table() -> TablePlane:
    return TablePlane(np.eye(4), (-1.0, 1.0, -1.0, 1.0), np.array([0.0, 0.0, -1.0, 0.6]), 100)


def make_fake_perception(latent_of, order=(2, 0, 1), spurious=True):
    """perceive_fn predicting each view's gt rectangles in a permuted order (pred k is gt
    order[k]), one mask shifted by a pixel, plus a spurious object on the background.
    latent_of(view, gt) -> the latent vector (or None)."""
    def perceive(frame, cfg):
        view = int(frame.color[0, 0, 0]) // 10 - 1
        labels = np.zeros((H, W), np.int32)
        objects = []
        for k, g in enumerate(order):
            r0, r1, c0, c1 = RECTS[view][g]
            shift = 1 if k == 0 else 0  # still IoU > 0.3 with its gt object
            labels[r0 + shift:r1 + shift, c0:c1] = k + 1
            objects.append(_estimate(g, latent_of(view, g)))
        if spurious:
            labels[H - 2:, W - 4:] = len(objects) + 1
            objects.append(_estimate(0, latent_of(view, 0)))
        labels[0, 0] = -1  # an invalid-depth pixel is ignored
        return PerceptionResult(_table(), objects, labels)
    return perceive


def test_assignment_finds_permuted_shifted_and_drops_weak_overlaps():
    masks = np.zeros((10, 10), np.int32)
    masks[0:4, 0:4] = 1
    masks[6:10, 6:10] = 2
    masks[0:4, 6:10] = 3
    labels = np.zeros((10, 10), np.int32)
    labels[6:10, 6:10] = 1          # pred 0 = gt 1 exactly
    labels[1:5, 0:4] = 2            # pred 1 = gt 0 shifted by one row (IoU 3/5)
    labels[0:1, 6:10] = 3           # pred 2 covers a quarter of gt 2 (IoU 0.25 < 0.3)
    labels[5, 0:3] = 4              # pred 3 on the background only
    gt_to_pred, iou = assign_predictions_to_gt(labels, masks, n_pred=4, n_gt=3, min_iou=0.3)
    assert gt_to_pred == {0: 1, 1: 0}
    assert iou.shape == (4, 3)
    assert iou[1, 0] == pytest.approx(12 / 20)
    assert iou[2, 2] == pytest.approx(0.25)
    # with a lower gate the weak overlap counts
    gt_to_pred, _ = assign_predictions_to_gt(labels, masks, 4, 3, min_iou=0.2)
    assert gt_to_pred == {0: 1, 1: 0, 2: 2}


def test_assignment_resamples_masks_of_another_size():
    masks = np.zeros((20, 20), np.int32)
    masks[0:10, 0:10] = 1
    labels = np.zeros((10, 10), np.int32)
    labels[0:5, 0:5] = 1
    gt_to_pred, iou = assign_predictions_to_gt(labels, masks, 1, 1)
    assert gt_to_pred == {0: 0}
    assert iou[0, 0] == pytest.approx(1.0)


def test_similarity_and_argmax():
    a = np.array([[1.0, 0.0], [0.0, 2.0]])
    b = np.array([[0.0, 5.0], [3.0, 0.1], [0.0, 0.0]])
    cos = similarity_matrix(a, b, "cosine")
    assert cos.shape == (2, 3)
    assert cos[1, 0] == pytest.approx(1.0)
    assert cos[0, 2] == 0.0  # a zero vector is like nothing
    assert list(match_by_similarity(cos)) == [1, 0]
    l2 = similarity_matrix(a, b, "l2")
    assert list(match_by_similarity(l2)) == [2, 2]  # the origin is nearest to both
    with pytest.raises(ConfigError, match="cosine or l2"):
        similarity_matrix(a, b, "dot")


def test_one_to_one_assignment_resolves_shared_favourites():
    sim = np.array([[0.9, 0.1], [0.8, 0.7]])
    assert list(match_by_similarity(sim, "best")) == [0, 0]
    assert list(match_by_similarity(sim, "one_to_one")) == [0, 1]
    with pytest.raises(ConfigError, match="impossible"):
        match_by_similarity(sim[:, :1], "one_to_one")
    with pytest.raises(ConfigError, match="best or one_to_one"):
        match_by_similarity(sim, "greedy")


def test_baseline_descriptor_and_standardise():
    d = describe_baseline(_estimate(1, None))
    assert d.shape == (6,)
    np.testing.assert_allclose(d, [0.1, 0.8, 0.2, 0.12, 0.08, 0.04])
    mean, std = standardise(np.array([[1.0, 5.0], [3.0, 5.0]]))
    np.testing.assert_allclose(mean, [2.0, 5.0])
    np.testing.assert_allclose(std, [1.0, 1.0])  # the constant column keeps std 1


def _latent(g, noise_seed):
    # distinct directions per gt object, slightly different in each view
    rng = np.random.default_rng(noise_seed)
    return np.eye(4)[g] * 2.0 + 0.1 * rng.normal(size=4) + 0.5


def test_perfect_latents_match_every_object(data_dir):
    fake = make_fake_perception(lambda v, g: _latent(g, 10 * v + g))
    result = evaluate_object_matching(data_dir, BuildConfig(), perceive_fn=fake)
    s = result["summary"]
    assert s["n_objects"] == 3 and s["n_scenes_counted"] == 1 and s["n_scenes"] == 2
    assert s["skipped"] == {"too_few_views": 1}
    assert s["methods"]["latent_cosine"]["accuracy"] == 1.0
    assert s["methods"]["latent_l2"]["accuracy"] == 1.0
    assert s["methods"]["latent_std_cosine"]["accuracy"] == 1.0
    assert s["methods"]["latent_cosine_one_to_one"]["accuracy"] == 1.0
    # colours and extents differ per object and agree across views: the baseline is right too
    assert s["methods"]["baseline_cosine"]["accuracy"] == 1.0
    assert s["chance"] == pytest.approx(1 / 3)
    assert s["gt_assignment_rate"] == 1.0
    scene = result["scenes"][0]
    assert scene["n_pred"] == [4, 4] and scene["n_assigned"] == [3, 3]
    assert scene["common"] == ["object_00", "object_01", "object_02"]
    assert scene["matches"]["latent_cosine"]["pred"] == scene["common"]
    json.dumps(result)  # JSON-ready: no numpy left


def test_swapped_latents_match_no_object(data_dir):
    # view 1 latents rotated among the objects: every best match is the wrong object
    fake = make_fake_perception(lambda v, g: _latent(g if v == 0 else (g + 1) % 3, 10 * v + g))
    s = evaluate_object_matching(data_dir, BuildConfig(), perceive_fn=fake)["summary"]
    assert s["methods"]["latent_cosine"]["accuracy"] == 0.0
    assert s["methods"]["latent_l2"]["accuracy"] == 0.0
    assert s["methods"]["latent_cosine_one_to_one"]["accuracy"] == 0.0
    assert s["methods"]["baseline_cosine"]["accuracy"] == 1.0  # the baseline does not see z_k


def test_object_missed_in_one_view_is_not_counted(data_dir):
    def perceive(frame, cfg):
        view = int(frame.color[0, 0, 0]) // 10 - 1
        order = (2, 0, 1) if view == 0 else (0, 1)  # gt 2 is not found in view 1
        return make_fake_perception(lambda v, g: _latent(g, g), order, spurious=False)(frame, cfg)
    result = evaluate_object_matching(data_dir, BuildConfig(), perceive_fn=perceive)
    s = result["summary"]
    assert s["n_objects"] == 2 and s["chance"] == pytest.approx(0.5)
    assert result["scenes"][0]["common"] == ["object_00", "object_01"]
    assert s["gt_assignment_rate"] == pytest.approx(5 / 6)


def test_perception_failure_skips_the_scene(data_dir):
    def failing(frame, cfg):
        raise PerceptionError("no table plane found")
    result = evaluate_object_matching(data_dir, BuildConfig(), perceive_fn=failing)
    assert result["summary"]["n_objects"] == 0
    assert result["summary"]["methods"]["latent_cosine"]["accuracy"] is None
    assert result["scenes"][0]["skipped"] == "perception_failed"
    assert "no table plane" in result["scenes"][0]["error"]
    print_matching_report(result, Console(record=True, width=100))  # prints with no objects


def test_backend_without_latents_is_refused(data_dir):
    fake = make_fake_perception(lambda v, g: None)
    with pytest.raises(ConfigError, match="--backend dreamup3d"):
        evaluate_object_matching(data_dir, BuildConfig(), backend="geometric", perceive_fn=fake)


def test_bad_views_and_limit(data_dir):
    fake = make_fake_perception(lambda v, g: _latent(g, g))
    with pytest.raises(ConfigError, match="two different view"):
        evaluate_object_matching(data_dir, BuildConfig(), views=(0, 0), perceive_fn=fake)
    with pytest.raises(ConfigError, match="limit"):
        evaluate_object_matching(data_dir, BuildConfig(), limit=0, perceive_fn=fake)
    result = evaluate_object_matching(data_dir, BuildConfig(), limit=1, perceive_fn=fake)
    assert result["summary"]["n_scenes"] == 1


def test_report_prints_accuracies(data_dir):
    fake = make_fake_perception(lambda v, g: _latent(g, 10 * v + g))
    result = evaluate_object_matching(data_dir, BuildConfig(), perceive_fn=fake)
    console = Console(record=True, width=100)
    print_matching_report(result, console)
    text = console.export_text()
    assert "z_k, cosine" in text and "100.0 %" in text and "33.3 %" in text
    assert "3 objects in 1 of 2 scenes" in text


def test_cli_refuses_other_backends_with_matching(data_dir):
    from typer.testing import CliRunner
    from real2sim_cli import data_commands  # noqa: F401  registers eval
    from real2sim_cli.main import app

    result = CliRunner().invoke(app, ["eval", str(data_dir), "--matching",
                                      "--backend", "geometric"])
    assert result.exit_code == ConfigError.exit_code
    text = result.output.strip()
    assert text.startswith("error:") and "\n" not in text
    assert "--matching" in text and "dreamup3d" in text


HELDOUT = Path(__file__).resolve().parents[2] / "data" / "heldout"
CHECKPOINT = Path(__file__).resolve().parents[2] / "assets" / "models" / "dreamup3d_small.pt"


@pytest.mark.skipif(not (HELDOUT / "dataset.json").is_file() or not CHECKPOINT.is_file(),
                    reason="needs data/heldout and the shipped checkpoint")
def test_shipped_model_on_one_heldout_scene():
    # the real perception: both views perceived, latents present, gt objects assigned
    result = evaluate_object_matching(HELDOUT, BuildConfig(), backend="dreamup3d", limit=1)
    scene = result["scenes"][0]
    assert scene["error"] is None and scene["n_views_run"] == 2
    assert min(scene["n_assigned"]) >= 1
    if scene["skipped"] is None:
        sim = np.asarray(scene["matches"]["latent_cosine"]["similarity"])
        assert sim.shape == (len(scene["common"]),) * 2
        assert np.all(np.abs(sim) <= 1.0 + 1e-6)
