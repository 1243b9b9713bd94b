"""Each layout produces what it claims; cameras cover every roll; the library split."""
import dataclasses
import json

import numpy as np
import pytest
import trimesh

from real2sim.synth.cameras import camera_roll_elevation, sample_cameras
from real2sim.synth.compose import scene_streams
from real2sim.synth.config import SynthConfig
from real2sim.synth.dataset import load_dataset
from real2sim.synth.background import gripper_mesh
from real2sim.synth.generate import generate_dataset
from real2sim.synth.render import SURFACE_OBJECT, SURFACE_VIEW_EXTRA
from synth_helpers import make_raycaster

# procedural objects only (no shared data needed), 160x120 noise-free D435-like views
CLEAN = SynthConfig(sensors=("d435",), image_scale=0.25, workers=1, noise_axial=False,
                    noise_edges=False, noise_holes=False, noise_quantise=False)


def _scene(tmp_path, layout, seed=2):
    cfg = dataclasses.replace(CLEAN, layout=layout)
    return load_dataset(generate_dataset(tmp_path / layout, 1, 2, seed, cfg)).load_scene(0)


def _points_table(view):
    """(H, W, 3) table-frame points of the depth image (0 where no depth)."""
    k = view.intrinsics
    rows, cols = np.mgrid[:k.height, :k.width]
    z = view.depth_m
    cam = np.stack([(cols - k.cx) * z / k.fx, (rows - k.cy) * z / k.fy, z], -1)
    return cam @ view.world_from_cam[:3, :3].T + view.world_from_cam[:3, 3]


def _inside_static(points, static, margin=0.002):
    local = (points - np.asarray(static["world_from_static"])[:3, 3]) @ \
        np.asarray(static["world_from_static"])[:3, :3]
    return np.all(np.abs(local) <= np.asarray(static["size"]) / 2 + margin, axis=-1)


def _static_pixels_are_background(scene, kinds):
    statics = [s for s in scene.extra["statics"] if s["kind"] in kinds]
    assert statics
    seen = 0
    for view in scene.views:
        points = _points_table(view)
        on_static = np.zeros(view.masks.shape, bool)
        for static in statics:
            on_static |= _inside_static(points, static) & (view.depth_m > 0)
        # objects resting on the bin floor share its top plane within the mm depth rounding
        if on_static.any():
            assert np.mean(view.masks[on_static] != 0) < 0.02
        seen += int(on_static.sum())
    return seen


def test_bin_walls_are_background_and_objects_rest_in_the_bin(tmp_path):
    scene = _scene(tmp_path, "bin")
    assert scene.layout == "bin"
    walls = [s for s in scene.extra["statics"] if s["name"].startswith("bin_wall")]
    assert len(walls) == 4 and all(0.04 <= s["size"][2] <= 0.15 for s in walls)
    assert _static_pixels_are_background(scene, ("bin",)) > 50
    assert "bin" in [o.support for o in scene.objects]


def test_stack_rests_on_an_object_and_is_physically_plausible(tmp_path):
    scene = _scene(tmp_path, "stack")
    stacked = [(k, o.support) for k, o in enumerate(scene.objects) if isinstance(o.support, int)]
    assert stacked
    assert scene.extra["at_rest"] and scene.extra["max_penetration_m"] < 0.003
    for k, below in stacked:
        upper, lower = scene.objects[k].mesh_world(), scene.objects[below].mesh_world()
        assert upper.bounds[0, 2] > 0.004  # off the table
        assert below in scene.objects[k].touching
        assert upper.bounds[0, 2] < lower.bounds[1, 2] + 0.003  # on top, not floating
        samples = trimesh.sample.sample_surface(upper, 300, seed=0)[0]
        depth_inside = trimesh.proximity.signed_distance(lower, samples)  # > 0 inside
        assert depth_inside.max() < 0.002  # resting on it, not sunk into it


def test_clutter_has_touching_pairs(tmp_path):
    scene = _scene(tmp_path, "clutter")
    assert 6 <= len(scene.objects) <= 12
    pairs = {(k, j) for k, o in enumerate(scene.objects) for j in o.touching}
    assert pairs and all((j, k) in pairs for k, j in pairs)  # symmetric


def test_edge_distractors_are_background(tmp_path):
    seen = 0
    for seed in range(4, 8):  # until the distractors are in view
        scene = _scene(tmp_path / str(seed), "edge", seed=seed)
        kinds = {s["kind"] for s in scene.extra["statics"]}
        assert kinds and kinds <= {"wall", "monitor", "floor_box"}
        sx, sy = scene.table_size[:2]
        for static in scene.extra["statics"]:  # none of them stands on the table top
            center = np.asarray(static["world_from_static"])[:3, 3]
            assert abs(center[0]) > sx / 2 or abs(center[1]) > sy / 2
        seen += _static_pixels_are_background(scene, kinds)
        if seen > 50:
            break
    assert seen > 50


def test_gripper_is_background():
    rng = np.random.default_rng(1)
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    box.apply_translation([0, 0, 0.05])
    caster = make_raycaster([box], CLEAN)
    from real2sim.synth.cameras import sensor_intrinsics, sensor_model
    intr = sensor_intrinsics(sensor_model("d435", CLEAN), 0.25)
    cam = sample_cameras(rng, 1, CLEAN)[0]
    gripper = None
    while gripper is None:
        gripper = gripper_mesh(rng, intr, cam.table_from_cam, cam.distance_m)
    view = caster.render(cam.table_from_cam, intr, rng, gripper, np.full(3, 0.3, np.float32))
    on_gripper = view.surface == SURFACE_VIEW_EXTRA
    assert on_gripper.sum() > 20 and np.all(view.masks[on_gripper] == 0)
    assert np.all(view.masks[view.surface == SURFACE_OBJECT] == 1)
    border = np.concatenate([on_gripper[0], on_gripper[-1], on_gripper[:, 0], on_gripper[:, -1]])
    assert border.any()  # it enters from the image border


def test_rolls_cover_the_full_circle_over_50_scenes():
    cfg = SynthConfig()
    rolls, elevations = [], []
    for i in range(50):
        cams = sample_cameras(np.random.default_rng(scene_streams(7, i)["cameras"]), 1, cfg)
        for cam in cams:
            roll, elevation = camera_roll_elevation(cam.table_from_cam)
            assert roll == pytest.approx(cam.roll_rad, abs=1e-6)
            assert elevation == pytest.approx(cam.elevation_rad, abs=1e-6)
            assert 0.4 <= cam.distance_m <= 1.2
            rolls.append(roll)
            elevations.append(elevation)
    sectors = np.floor((np.asarray(rolls) + np.pi) / (np.pi / 4)).astype(int) % 8
    assert set(sectors.tolist()) == set(range(8))  # every 45-degree sector, upside down too
    assert min(elevations) >= np.radians(30) - 1e-9 and max(elevations) <= np.radians(90)
    assert max(elevations) > np.radians(80)  # nearly straight down happens


def test_views_record_roll_elevation_and_visibility(tmp_path):
    scene = _scene(tmp_path, "sparse")
    for v, view in enumerate(scene.views):
        assert view.roll_rad == pytest.approx(camera_roll_elevation(view.world_from_cam)[0],
                                              abs=1e-5)
        assert view.extra["sensor"] == "d435"
        for obj in scene.objects:
            assert 0.0 <= obj.visible_fraction[v] <= 1.0
    assert any(o.visible_fraction[0] > 0.5 for o in scene.objects)


def test_library_split_is_seeded_recorded_and_balanced(tmp_path, shared_data_dir):
    from real2sim.synth.library import build_library, sample_object
    dirs = (str(shared_data_dir / "meshes"), str(shared_data_dir / "meshes_extra"))
    cfg = dataclasses.replace(CLEAN, meshes_dirs=dirs, layout="sparse")
    library = build_library(cfg)
    split = library.split_names()
    assert split["train"] and split["heldout"] and not set(split["train"]) & set(split["heldout"])
    assert build_library(dataclasses.replace(cfg, split_seed=1)).split_names() != split
    rng = np.random.default_rng(0)
    families = [sample_object(rng, library, "train", False, cfg).family for _ in range(400)]
    shares = {f: families.count(f) / len(families) for f in set(families)}
    assert len(shares) >= 10 and max(shares.values()) < 0.25
    extra_only = dataclasses.replace(cfg, meshes_dirs=dirs[1:])  # no YCB repair: faster
    out = generate_dataset(tmp_path / "d", 1, 1, seed=3, cfg=extra_only)
    info = json.loads((out / "dataset.json").read_text())
    assert info["library"]["heldout"] == build_library(extra_only).split_names()["heldout"]
    assert set(info["library"]["heldout"]) <= set(split["heldout"])  # one split per name


def test_thin_objects_in_every_layout_at_the_documented_rate():
    from real2sim.synth.layouts import plan_layout
    from real2sim.synth.library import build_library
    cfg = dataclasses.replace(CLEAN, shape_families=("box", "cylinder", "sphere"))
    library = build_library(cfg)
    rng = np.random.default_rng(0)
    for layout in ("sparse", "clutter", "stack", "bin", "edge"):
        shapes = [s for _ in range(12) for s in
                  plan_layout(layout, rng, library, "train", cfg, 0.0).shapes]
        thin = [s for s in shapes if s.thin]
        assert all(0.004 <= s.mesh.extents.min() <= 0.016 for s in thin)
        assert 0.08 < len(thin) / len(shapes) < 0.45, layout  # 0.2 (stack bases 0.35)
