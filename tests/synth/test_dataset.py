"""Loader of the synthetic data set format: round trip on a hand-written folder, errors."""
import json

import numpy as np
import pytest
import trimesh
from PIL import Image

from real2sim.errors import DataError
from real2sim.synth.dataset import load_dataset


def _write_tiny(root, version=2):
    root.mkdir()
    (root / "dataset.json").write_text(json.dumps(
        {"format": "real2sim-synth", "version": version, "seed": 3, "scenes": 1, "views": 1,
         "config": {}}))
    scene = root / "scene_00000"
    (scene / "meshes").mkdir(parents=True)
    trimesh.creation.box((0.1, 0.2, 0.3)).export(scene / "meshes" / "object_00.obj")
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.0, 0.15]
    (scene / "scene.json").write_text(json.dumps({
        "objects": [{"name": "object_00", "kind": "box", "mesh": "meshes/object_00.obj",
                     "world_from_object": pose.tolist(), "symmetry": "none",
                     "color": [10, 20, 30]}],
        "table": {"size": [1.0, 0.8, 0.04], "top_z": 0.0}}))
    view = scene / "view_00"
    view.mkdir()
    depth_mm = np.full((6, 8), 700, np.uint16)
    depth_mm[0, 0] = 0
    Image.fromarray(depth_mm).save(view / "depth.png")
    Image.fromarray(np.full((6, 8, 3), 200, np.uint8)).save(view / "color.png")
    masks = np.zeros((6, 8), np.uint8)
    masks[2:4, 2:5] = 1
    Image.fromarray(masks).save(view / "masks.png")
    (view / "camera.json").write_text(json.dumps({
        "fx": 10.0, "fy": 10.0, "cx": 3.5, "cy": 2.5, "width": 8, "height": 6,
        "depth_scale": 0.001, "world_from_camera": np.eye(4).tolist()}))
    return root


def test_round_trip_hand_written(tmp_path):
    ds = load_dataset(_write_tiny(tmp_path / "d"))
    assert ds.scene_ids == ["scene_00000"] and len(ds) == 1 and ds.seed == 3
    scene = ds.load_scene(0)
    assert scene.scene_id == "scene_00000"
    assert np.allclose(scene.table_size, [1.0, 0.8, 0.04])
    obj = scene.objects[0]
    assert (obj.name, obj.kind, obj.symmetry, obj.color) == ("object_00", "box", "none",
                                                             (10, 20, 30))
    assert obj.mesh.is_watertight and np.isclose(obj.mesh.volume, 0.006)
    assert np.isclose(obj.mesh_world().bounds[0, 2], 0.0)
    view = scene.views[0]
    assert view.intrinsics.width == 8 and view.color.shape == (6, 8, 3)
    assert view.depth_m.dtype == np.float32 and view.depth_m[1, 1] == pytest.approx(0.7)
    assert view.depth_m[0, 0] == 0.0
    assert view.masks.max() == 1 and view.masks.sum() == 6
    assert ds.load_scene("scene_00000").scene_id == "scene_00000"


def test_missing_dataset_json(tmp_path):
    root = _write_tiny(tmp_path / "d")
    (root / "dataset.json").unlink()
    with pytest.raises(DataError, match="dataset.json is missing"):
        load_dataset(root)


def test_wrong_version(tmp_path):
    with pytest.raises(DataError, match="version 3 is not supported"):
        load_dataset(_write_tiny(tmp_path / "d", version=3))


def test_version_1_data_refused_with_the_fix(tmp_path):
    with pytest.raises(DataError, match=r"version 1 is not supported \(version 1 has no "
                                        r"layouts.*regenerate the data set with `real2sim synth`"):
        load_dataset(_write_tiny(tmp_path / "d", version=1))


def test_missing_folder_and_bad_index(tmp_path):
    with pytest.raises(DataError, match="does not exist"):
        load_dataset(tmp_path / "nope")
    ds = load_dataset(_write_tiny(tmp_path / "d"))
    with pytest.raises(DataError, match="out of range"):
        ds.load_scene(5)


def test_missing_view_file(tmp_path):
    root = _write_tiny(tmp_path / "d")
    (root / "scene_00000" / "view_00" / "masks.png").unlink()
    with pytest.raises(DataError, match="masks image"):
        load_dataset(root).load_scene(0)
