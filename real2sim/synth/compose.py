"""One synthetic scene: layout, drop, ground truth, appearance, views; written to its folder.

Each scene depends only on (seed, scene index) through the named random streams of
scene_streams, so it is the same whatever the worker count or the data set size.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from real2sim.synth.appearance import (make_table_texture, sample_lighting, sample_materials)
from real2sim.synth.cameras import (sample_cameras, sensor_intrinsics, sensor_model,
                                    sensor_noise_config)
from real2sim.synth.config import SynthConfig
from real2sim.synth.background import gripper_mesh
from real2sim.synth.drop import drop_objects
from real2sim.synth.layouts import LayoutPlan, choose_layout, plan_layout
from real2sim.synth.library import build_library
from real2sim.synth.noise import corrupt_depth
from real2sim.synth.render import SceneLook, SceneRaycaster
from real2sim.synth.truth import touching_pairs, visible_fractions
from real2sim.synth.write import round_matrix, write_json, write_obj, write_view

_STREAMS = ("objects", "drop", "colors", "cameras", "wood", "render", "noise", "layout",
            "distractors")
_STATIC_RGB = {"bin": [[0.15, 0.3, 0.7], [0.2, 0.2, 0.22], [0.85, 0.85, 0.82], [0.7, 0.15, 0.1],
                       [0.55, 0.6, 0.6]],
               "wall": [[0.85, 0.84, 0.8], [0.6, 0.65, 0.7], [0.75, 0.7, 0.6]],
               "monitor": [[0.05, 0.05, 0.06]], "floor_box": [[0.6, 0.45, 0.3]]}
_LATTICE_STRIDE, _LATTICE_MARGIN = 8, 160  # visible-fraction lattice, pixels


def scene_streams(seed: int, index: int) -> dict[str, np.random.SeedSequence]:
    """The independent random streams of scene `index`, keyed by purpose."""
    return {name: np.random.SeedSequence([int(seed), int(index)], spawn_key=(k,))
            for k, name in enumerate(_STREAMS)}


def settle_layout(rng_layout, rng_drop, cfg: SynthConfig, split: str, azimuth_rad: float,
                  layout: str):
    """(plan, drop result, touching) of the first attempt whose layout claim holds (a stack
    has an object resting on an object, clutter a touching pair, a bin an object in it)."""
    library = build_library(cfg)
    best = None
    for _ in range(max(1, cfg.layout_attempts)):
        plan = plan_layout(layout, rng_layout, library, split, cfg, azimuth_rad)
        drop = drop_objects(plan.shapes, rng_drop, cfg, spawn=plan.spawn, statics=plan.statics,
                            keep=_keep_fn(plan, cfg), min_kept=1)
        meshes = [plan.shapes[i].mesh.copy().apply_transform(p)
                  for i, p in zip(drop.kept, drop.world_from_object)]
        touching = touching_pairs(meshes)
        best = (plan, drop, touching, meshes)
        if _claim_holds(plan.layout, drop, touching):
            break
    return best


def _keep_fn(plan: LayoutPlan, cfg: SynthConfig):
    sx, sy, _ = cfg.table_size_m
    if plan.inner_bin is None:
        return lambda p: bool(p[2, 3] > 0.0 and abs(p[0, 3]) < sx / 2 and abs(p[1, 3]) < sy / 2)
    hx, hy, table_from_bin = plan.inner_bin
    bin_from_table = np.linalg.inv(table_from_bin)

    def inside(p):
        local = bin_from_table[:3, :3] @ p[:3, 3] + bin_from_table[:3, 3]
        return bool(abs(local[0]) < hx and abs(local[1]) < hy and local[2] > 0.0)
    return inside


def _claim_holds(layout: str, drop, touching) -> bool:
    if not drop.kept:
        return False
    if layout == "stack":
        return any(isinstance(s, int) for s in drop.support)
    if layout == "clutter":
        return any(touching)
    if layout == "bin":
        return "bin" in drop.support
    return True


def _static_meshes(plan: LayoutPlan, rng) -> tuple[list[trimesh.Trimesh], np.ndarray]:
    meshes, rgb, chosen = [], [], {}
    for part in plan.statics:
        box = trimesh.creation.box(part.size_m)
        box.apply_transform(part.table_from_part)
        meshes.append(box)
        palette = _STATIC_RGB[part.kind]
        chosen.setdefault(part.kind, palette[int(rng.integers(len(palette)))])
        rgb.append(chosen[part.kind])
    return meshes, np.asarray(rgb, np.float32).reshape(-1, 3)


def generate_scene(scene_dir: Path, seed: int, index: int, n_views: int,
                   cfg: SynthConfig) -> dict:
    """Build, drop, render and write one scene folder; returns a small summary dict."""
    streams = scene_streams(seed, index)
    rng_layout = np.random.default_rng(streams["layout"])
    library = build_library(cfg)
    has_heldout = bool(library.split_names()["heldout"])
    split = "heldout" if has_heldout and rng_layout.random() < cfg.heldout_scene_fraction \
        else "train"
    sensor = sensor_model(cfg.sensors[int(rng_layout.integers(len(cfg.sensors)))], cfg)
    azimuth0 = float(rng_layout.uniform(0, 2 * np.pi))
    plan, drop, touching, meshes = settle_layout(
        np.random.default_rng(streams["objects"]), np.random.default_rng(streams["drop"]), cfg,
        split, azimuth0, choose_layout(rng_layout, cfg, index))
    shapes = [plan.shapes[i] for i in drop.kept]
    rng_colors = np.random.default_rng(streams["colors"])
    materials = sample_materials(rng_colors, len(shapes), [s.face_rgb is not None for s in shapes],
                                 sensor.dark_dropout, cfg)
    statics, statics_rgb = _static_meshes(plan, rng_colors)
    look = SceneLook(materials, [np.linalg.inv(p) for p in drop.world_from_object],
                     [s.face_rgb for s in shapes], statics_rgb,
                     make_table_texture(np.random.default_rng(streams["wood"]),
                                        cfg.table_size_m[:2]),
                     rng_colors.uniform(0.2, 0.5, 3).astype(np.float32),
                     sample_lighting(rng_colors))
    raycaster = SceneRaycaster(meshes, statics, look, cfg)
    cameras = sample_cameras(np.random.default_rng(streams["cameras"]), n_views, cfg,
                             min_distance_m=sensor.noise.get("min_range_m", 0.0) + 0.15,
                             target_offset_m=plan.target_offset_m, azimuth_offset_rad=azimuth0)
    intrinsics = sensor_intrinsics(sensor, cfg.image_scale)
    noise_cfg = sensor_noise_config(sensor, cfg)
    render_rng = np.random.default_rng(streams["render"])
    rng_distractors = np.random.default_rng(streams["distractors"])
    visible = []
    for v, cam in enumerate(cameras):
        gripper = None
        if plan.layout == "edge" and rng_distractors.random() < 0.6:
            gripper = gripper_mesh(rng_distractors, intrinsics, cam.table_from_cam,
                                   cam.distance_m, noise_cfg.min_range_m + 0.05)
        view = raycaster.render(cam.table_from_cam, intrinsics, render_rng, gripper,
                                rng_distractors.uniform(0.1, 0.8, 3).astype(np.float32))
        amodal = raycaster.amodal_counts(cam.table_from_cam, intrinsics, _LATTICE_STRIDE,
                                         _LATTICE_MARGIN - _LATTICE_MARGIN % _LATTICE_STRIDE)
        visible.append(visible_fractions(view.masks, amodal, _LATTICE_STRIDE))
        noise_seed = np.random.SeedSequence(streams["noise"].entropy,
                                            spawn_key=(*streams["noise"].spawn_key, v))
        depth_m = corrupt_depth(view.depth_m, intrinsics.fx, noise_seed, noise_cfg,
                                dropout=view.dropout)
        write_view(scene_dir / f"view_{v:02d}", view.color, depth_m, view.masks, intrinsics,
                   cam.table_from_cam, cfg.png_compress_level, n_objects=len(shapes), extra={
                       "sensor": sensor.name, "roll_rad": round(cam.roll_rad, 6),
                       "elevation_rad": round(cam.elevation_rad, 6),
                       "azimuth_rad": round(cam.azimuth_rad, 6),
                       "distance_m": round(cam.distance_m, 6), "gripper": gripper is not None,
                       "visible_fraction": visible[-1]})
    _write_scene_json(scene_dir, shapes, drop, touching, materials, visible, plan, split, cfg,
                      (seed, index))
    return {"scene": scene_dir.name, "objects": len(shapes), "layout": plan.layout,
            "settle_s": drop.settle_s}


def _write_scene_json(scene_dir, shapes, drop, touching, materials, visible, plan, split, cfg,
                      seed_index) -> None:
    (scene_dir / "meshes").mkdir(parents=True, exist_ok=True)
    objects = []
    for k, (shape, pose) in enumerate(zip(shapes, drop.world_from_object)):
        name = f"object_{k:02d}"
        write_obj(scene_dir / "meshes" / f"{name}.obj", shape.mesh.vertices, shape.mesh.faces)
        rgb = materials[k].rgb if shape.face_rgb is None or materials[k].kind != "native" \
            else shape.face_rgb.mean(axis=0) / 255.0
        objects.append({
            "name": name, "kind": shape.kind, "mesh": f"meshes/{name}.obj",
            "world_from_object": round_matrix(pose), "symmetry": shape.symmetry,
            "color": [int(round(float(c) * 255)) for c in rgb], "family": shape.family,
            "split": shape.split, "thin": shape.thin, "material": materials[k].kind,
            "support": drop.support[k], "touching": touching[k],
            "visible_fraction": [view[k] for view in visible]})
    write_json(scene_dir / "scene.json", {
        "objects": objects, "layout": plan.layout, "split": split,
        "table": {"size": [float(v) for v in cfg.table_size_m], "top_z": 0.0},
        "statics": [{"name": p.name, "kind": p.kind, "size": [round(v, 6) for v in p.size_m],
                     "world_from_static": round_matrix(p.table_from_part)}
                    for p in plan.statics],
        "seed": [int(v) for v in seed_index], "settle_s": round(drop.settle_s, 4),
        "at_rest": drop.at_rest, "max_penetration_m": round(drop.max_penetration_m, 6)})
