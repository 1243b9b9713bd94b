"""Primitive tolerances measured on built objects: which boxes and cylinders get the primitive
of their own kind, and which objects get a primitive worse than their mesh.

    .venv/bin/python scripts/primitive_tolerances.py build/c12/train --scenes 0:100 \
        --cache build/primitive_study/train.pkl --variant 3.5,1.5,6,0.15,max
    .venv/bin/python scripts/primitive_tolerances.py build/heldout_layouts --scenes 0:100 \
        --cache build/primitive_study/heldout.pkl --variant 3.5,1.5,6,0.15,max

Builds each scene's first view with the default config (its own segmentation, completion and
meshing), and keeps every object the evaluation matches to a gt object: the visual mesh and
the observed points in the object's box frame (what the fitter sees), and the gt mesh moved
into that frame. --cache stores them (a later run with the same --cache only measures). Then,
for the defaults and each --variant (RMS_MM,MEDIAN_MM,P90_MM,VOLUME_RTOL,SCORE; SCORE "sum":
mesh RMS + 2 x observed median ranks the kinds, as the build does; "max": the larger of the
two, before session 10), it prints
- own kind: gt boxes and cylinders (by family or kind) given the primitive of their own kind,
  of those matched;
- accepted: objects given any primitive; worse: accepted primitives whose volume IoU with the
  gt mesh is more than 0.05 below the visual mesh's (2 mm grid); wrong kind: gt boxes and
  cylinders given another primitive; IoU change: mean over the accepted, primitive - mesh.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import pickle
from pathlib import Path

import numpy as np

FAMILIES = {"box": "box", "cylinder": "cylinder"}  # gt family/kind -> its primitive
GRID_M = 0.002
WORSE_BY = 0.05


def collect(data: Path, scenes: range) -> list[dict]:
    """Matched objects of the default build of each scene (see the module docstring)."""
    from real2sim.config import BuildConfig
    from real2sim.errors import Real2SimError
    from real2sim.eval.runner import frame_from_view, map_build_to_gt
    from real2sim.eval.score import EvalConfig, make_gt_objects, score_scene
    from real2sim.geometry.object import build_visual_mesh
    from real2sim.perception.boxes import fit_min_volume_box
    from real2sim.pipeline import build_scene_from_frame
    from real2sim.scene_report import object_names
    from real2sim.synth.dataset import load_dataset

    cfg = dataclasses.replace(BuildConfig(), render=dataclasses.replace(BuildConfig().render,
                                                                         preview=False))
    dataset, objects = load_dataset(data), []
    for i in scenes:
        if i >= len(dataset):
            break
        scene = dataset.load_scene(i)
        view = scene.views[0]
        kinds = {o["name"]: FAMILIES.get(o.get("family"), FAMILIES.get(o["kind"], ""))
                 for o in json.loads((scene.path / "scene.json").read_text())["objects"]}
        gt = make_gt_objects(scene, fit_min_volume_box)
        try:
            build = build_scene_from_frame(frame_from_view(view, cfg.input), cfg, out_dir=None)
        except Real2SimError as exc:  # e.g. a bin whose objects are not found: nothing to fit
            print(f"{scene.scene_id} {scene.layout}: skipped ({exc})", flush=True)
            continue
        record = score_scene(map_build_to_gt(build, view.world_from_cam, 0.0), gt, view.masks,
                             EvalConfig(), cfg.seed + 1000 * i)
        perception = build.perception
        index = {name: k for k, name in enumerate(object_names(len(perception.objects)))}
        gt_from_table = np.asarray(view.world_from_cam) @ np.linalg.inv(
            perception.table.table_from_cam)
        gt_by_name = {g.name: g for g in gt}
        for match in record["objects"]:
            if match["pred"] is None:
                continue
            estimate = perception.objects[index[match["pred"]]]
            table_from_box = estimate.box.table_from_box()
            box_from_table = np.linalg.inv(table_from_box)
            mesh, _ = build_visual_mesh(estimate.grid, cfg.mesh)
            truth = gt_by_name[match["gt"]].mesh_gt.copy().apply_transform(
                np.linalg.inv(gt_from_table @ table_from_box))
            observed = estimate.points_table @ box_from_table[:3, :3].T + box_from_table[:3, 3]
            objects.append({"scene": scene.scene_id, "layout": scene.layout,
                            "kind": kinds[match["gt"]], "vertices": mesh.vertices,
                            "faces": mesh.faces, "observed": observed,
                            "gt_vertices": truth.vertices, "gt_faces": truth.faces})
        print(f"{scene.scene_id} {scene.layout}: {len(record['objects'])} gt objects", flush=True)
    return objects


def measure(objects: list[dict]) -> list[dict]:
    """Per object: every kind's refined candidate with its gt volume IoU, and the mesh's."""
    import trimesh

    from real2sim.config import CollisionConfig
    from real2sim.geometry.primitives import primitive_candidates, signed_distance

    out = []
    for obj in objects:
        mesh = trimesh.Trimesh(obj["vertices"], obj["faces"], process=False)
        truth = trimesh.Trimesh(obj["gt_vertices"], obj["gt_faces"], process=False)
        lo = np.minimum(mesh.bounds[0], truth.bounds[0]) - 0.01
        hi = np.maximum(mesh.bounds[1], truth.bounds[1]) + 0.01
        axes = [np.arange(a, b, GRID_M) for a, b in zip(lo, hi)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        in_truth = truth.contains(grid)

        def iou(inside: np.ndarray) -> float:
            union = np.logical_or(inside, in_truth).sum()
            return float(np.logical_and(inside, in_truth).sum() / union) if union else 0.0

        candidates = [(c, iou(signed_distance(c.kind, np.asarray(c.size, float),
                                               (grid - c.pos_body) @ c.rotation_body) <= 0))
                      for c in primitive_candidates(mesh, CollisionConfig(), obj["observed"])]
        out.append({"kind": obj["kind"], "mesh_iou": iou(mesh.contains(grid)),
                    "candidates": candidates})
    return out


def choose(candidates: list, tolerances, score: str):
    """The (candidate, IoU) a build with these tolerances would write, or None (hulls)."""
    from real2sim.geometry.primitives import fit_error, meets_tolerances

    kept = [(c, i) for c, i in candidates if meets_tolerances(c, tolerances)]
    if score == "sum":
        rank = lambda ci: fit_error(ci[0])  # noqa: E731
    else:
        rank = lambda ci: max(ci[0].rms_m, ci[0].observed_median_m)  # noqa: E731
    return min(kept, key=rank) if kept else None


def summarise(measured: list[dict], tolerances, score: str) -> dict:
    picks = [(m, choose(m["candidates"], tolerances, score)) for m in measured]
    accepted = [(m, p) for m, p in picks if p is not None]
    return {"own kind": sum(1 for m, p in accepted if m["kind"] and p[0].kind == m["kind"]),
            "boxes and cylinders": sum(1 for m in measured if m["kind"]),
            "accepted": len(accepted), "objects": len(measured),
            "worse": sum(1 for m, p in accepted if p[1] < m["mesh_iou"] - WORSE_BY),
            "wrong kind": sum(1 for m, p in accepted if m["kind"] and p[0].kind != m["kind"]),
            "IoU change": float(np.mean([p[1] - m["mesh_iou"] for m, p in accepted]))
            if accepted else 0.0}


def parse_variant(text: str):
    from real2sim.config import CollisionConfig

    rms, median, p90, volume, score = text.split(",")
    if score not in ("sum", "max"):
        raise SystemExit(f"--variant {text}: SCORE must be sum or max")
    return (CollisionConfig(max_rms_m=float(rms) / 1000, max_observed_median_m=float(median) / 1000,
                            max_observed_p90_m=float(p90) / 1000, max_volume_rtol=float(volume)),
            score)


def main() -> None:
    from real2sim.config import CollisionConfig

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data", type=Path)
    parser.add_argument("--scenes", default="0:100", help="START:STOP of the data set's scenes")
    parser.add_argument("--cache", type=Path, required=True)
    parser.add_argument("--variant", action="append", default=[])
    args = parser.parse_args()
    if args.cache.is_file():
        objects = pickle.loads(args.cache.read_bytes())
    else:
        start, stop = (int(v) for v in args.scenes.split(":"))
        objects = collect(args.data, range(start, stop))
        args.cache.parent.mkdir(parents=True, exist_ok=True)
        args.cache.write_bytes(pickle.dumps(objects))
    measured = measure(objects)
    defaults = CollisionConfig()
    variants = [(defaults, "sum")] + [parse_variant(v) for v in args.variant]
    print("| RMS mm | median mm | p90 mm | volume | score | own kind | accepted | worse "
          "| wrong kind | IoU change |\n|---|---|---|---|---|---|---|---|---|---|")
    for tolerances, score in variants:
        s = summarise(measured, tolerances, score)
        print(f"| {1000 * tolerances.max_rms_m:g} | {1000 * tolerances.max_observed_median_m:g} "
              f"| {1000 * tolerances.max_observed_p90_m:g} | {tolerances.max_volume_rtol:g} "
              f"| {score} | {s['own kind']}/{s['boxes and cylinders']} "
              f"| {s['accepted']}/{s['objects']} | {s['worse']} | {s['wrong kind']} "
              f"| {s['IoU change']:+.3f} |")


if __name__ == "__main__":  # the build's CoACD pool spawns workers that re-import this file
    main()
