"""End to end: generate a tiny data set, read it back, check determinism and consistency."""
import dataclasses
import json

import numpy as np
import pytest

from real2sim.errors import DataError, OutputError
from real2sim.synth.config import SynthConfig
from real2sim.synth.dataset import load_dataset
from real2sim.synth.drop import drop_objects
from real2sim.synth.generate import generate_dataset
from real2sim.synth.cameras import sample_cameras, sensor_intrinsics, sensor_model
from real2sim.synth.render import look_at
from real2sim.synth.shapes import make_shape
from synth_helpers import make_raycaster

TINY = SynthConfig(sensors=("custom",), width=160, height=120, min_objects=2, max_objects=3,
                   workers=1, layout="sparse")


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_same_seed_byte_identical_and_worker_count_irrelevant(tmp_path):
    mixed = dataclasses.replace(TINY, layout="mixed", sensors=("d435", "l515"),
                                image_scale=0.25)
    a = generate_dataset(tmp_path / "a", 2, 2, seed=11, cfg=mixed)
    b = generate_dataset(tmp_path / "b", 2, 2, seed=11,
                         cfg=dataclasses.replace(mixed, workers=2))
    files_a, files_b = _files(a), _files(b)
    assert files_a.keys() == files_b.keys()
    differing = [k for k in files_a if files_a[k] != files_b[k] and k != "dataset.json"]
    assert not differing
    c = generate_dataset(tmp_path / "c", 2, 2, seed=12, cfg=mixed)
    assert _files(c)["scene_00000/view_00/depth.png"] != files_a["scene_00000/view_00/depth.png"]
    assert not list(tmp_path.glob(".*partial"))  # temp folders renamed away


def test_scene_independent_of_dataset_size(tmp_path):
    one = generate_dataset(tmp_path / "one", 1, 1, seed=4, cfg=TINY)
    two = generate_dataset(tmp_path / "two", 2, 1, seed=4, cfg=TINY)
    assert (one / "scene_00000/scene.json").read_bytes() == \
        (two / "scene_00000/scene.json").read_bytes()


def test_round_trip_through_loader(tmp_path):
    out = generate_dataset(tmp_path / "d", 2, 2, seed=3, cfg=TINY)
    ds = load_dataset(out)
    assert ds.scene_ids == ["scene_00000", "scene_00001"] and ds.n_views == 2
    info = json.loads((out / "dataset.json").read_text())
    assert info["format"] == "real2sim-synth" and info["version"] == 2
    assert SynthConfig.from_dict(info["config"]) == TINY
    for i in range(len(ds)):
        scene = ds.load_scene(i)
        assert 1 <= len(scene.objects) <= TINY.max_objects and len(scene.views) == 2
        for obj in scene.objects:
            assert obj.mesh.is_watertight and obj.mesh.volume > 0
            assert obj.mesh_world().bounds[0, 2] > -0.003
        for view in scene.views:
            assert view.color.shape == (120, 160, 3) and view.depth_m.shape == (120, 160)
            assert view.masks.max() <= len(scene.objects)
            assert view.intrinsics.width == 160
            assert np.allclose(view.world_from_cam[:3, :3] @ view.world_from_cam[:3, :3].T,
                               np.eye(3), atol=1e-6)


def test_noise_free_depth_backprojects_onto_the_objects(tmp_path):
    cfg = dataclasses.replace(TINY, noise_axial=False, noise_edges=False, noise_holes=False,
                              noise_quantise=False)
    scene = load_dataset(generate_dataset(tmp_path / "d", 1, 1, seed=8, cfg=cfg)).load_scene(0)
    view = scene.views[0]
    k_inv = np.linalg.inv(view.intrinsics.matrix())
    for k, obj in enumerate(scene.objects):
        rows, cols = np.nonzero(view.masks == k + 1)
        if len(rows) == 0:
            continue
        z = view.depth_m[rows, cols]
        assert np.all(z > 0)  # every mask pixel has depth
        points_cam = (k_inv @ np.stack([cols, rows, np.ones_like(cols)]).astype(float)) * z
        points_world = (view.world_from_cam[:3, :3] @ points_cam).T + view.world_from_cam[:3, 3]
        _, dist, _ = obj.mesh_world().nearest.on_surface(points_world[::7])
        assert np.median(dist) < 0.002 and dist.max() < 0.006  # mm-rounding of depth.png


def test_masks_have_valid_clean_depth():
    rng = np.random.default_rng(0)
    shapes = [make_shape(f, rng) for f in ("box", "cup", "sphere")]
    drop = drop_objects(shapes, rng, TINY)
    meshes = [shapes[i].mesh.copy().apply_transform(p)
              for i, p in zip(drop.kept, drop.world_from_object)]
    caster = make_raycaster(meshes, TINY)
    intr = sensor_intrinsics(sensor_model("custom", TINY), 1.0)
    seen = set()
    for cam in sample_cameras(rng, 3, TINY):
        view = caster.render(cam.table_from_cam, intr, rng)
        assert np.all(view.depth_m[view.masks > 0] > 0)
        seen |= set(np.unique(view.masks).tolist())
    assert seen - {0}  # objects are in view


def test_look_at_is_opencv():
    pose = look_at(np.array([0.0, -0.5, 0.5]), np.zeros(3))
    assert np.allclose(pose[:3, 2], np.array([0, 0.5, -0.5]) / np.sqrt(0.5))  # z forward
    assert pose[2, 1] < 0  # image down points down in the world
    assert np.isclose(np.linalg.det(pose[:3, :3]), 1.0)


def test_existing_output_needs_overwrite(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(OutputError, match="--overwrite"):
        generate_dataset(tmp_path / "d", 1, 1, seed=0, cfg=TINY)


def test_version_mismatch_after_generation(tmp_path):
    out = generate_dataset(tmp_path / "d", 1, 1, seed=0, cfg=TINY)
    info = json.loads((out / "dataset.json").read_text())
    info["version"] = 99
    (out / "dataset.json").write_text(json.dumps(info))
    with pytest.raises(DataError, match="version 99"):
        load_dataset(out)
