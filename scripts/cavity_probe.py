"""Dev probe of perception/cavity.py on synth scenes: which objects are found hollow, and the
carved grid's voxel IoU with the true mesh before and after the cavity (no meshing).

    OMP_NUM_THREADS=1 .venv/bin/python scripts/cavity_probe.py build/cj21/train 0 300 OUT.json
    .venv/bin/python scripts/cavity_probe.py --subset OUT.json build/cj21/train build/cav_dev

The second form links the scenes with a hollow object into a data set of their own, for whole
builds (`scripts/stability_eval.py build/cav_dev --no-real --config C`).
"""
import json
import os
import sys
from multiprocessing import Pool

import numpy as np

from real2sim.config import PerceptionConfig
from real2sim.eval.metrics import inside_mesh
from real2sim.perception.cavity import find_cavity, hollow_grid
from real2sim.perception.geometric import perceive_geometric
from real2sim.synth.dataset import load_dataset
from real2sim.types import RGBDFrame

CONTAINERS = ("bowl_pan", "plate", "mug_cup")


def family(obj) -> str:
    kind = obj.kind.split(":")[-1]
    if obj.family in CONTAINERS or kind == "cup":
        return obj.family if obj.family in CONTAINERS else "cup"
    return f"{obj.family}:{kind}"


def voxel_iou(grid, box, mesh_table) -> float:
    occupied = grid.occupancy.reshape(-1) > 0.5
    inside = inside_mesh(grid.centers_box() @ box.rotation.T + box.center, mesh_table)
    return np.count_nonzero(occupied & inside) / max(np.count_nonzero(occupied | inside), 1)


def probe_scene(args) -> list:
    data, index = args
    scene = load_dataset(data).load_scene(index)
    view = scene.views[0]
    frame = RGBDFrame(color=view.color, depth_m=view.depth_m, intrinsics=view.intrinsics)
    try:
        result = perceive_geometric(frame, PerceptionConfig(), complete=True)
    except Exception as exc:  # a scene without a table: nothing to probe
        print(index, "skipped:", exc)
        return []
    camera = result.table.table_from_cam[:3, 3]
    table_from_world = result.table.table_from_cam @ np.linalg.inv(view.world_from_cam)
    masks = view.masks.reshape(-1)
    rows = []
    for obj in result.objects:
        gt = int(np.bincount(masks[obj.pixel_indices]).argmax())
        if gt == 0:
            continue
        truth = scene.objects[gt - 1]
        tilt = float(np.degrees(np.arccos(np.clip(truth.world_from_object[2, 2], -1, 1))))
        cavity = find_cavity(obj.points_table, camera, 0.004, (obj.grid, obj.box))
        row = dict(scene=index, layout=scene.layout, family=family(truth), tilt_deg=tilt,
                   hollow=cavity is not None)
        if cavity is not None:
            mesh = truth.mesh.copy().apply_transform(table_from_world @ truth.world_from_object)
            row["iou_before"] = voxel_iou(obj.grid, obj.box, mesh)
            row["iou_after"] = voxel_iou(hollow_grid(obj.grid, obj.box, cavity), obj.box, mesh)
        rows.append(row)
    return rows


def summary(rows: list) -> None:
    containers = [r for r in rows if r["family"] in CONTAINERS + ("cup",)]
    upright = [r for r in containers if r["tilt_deg"] < 30]
    false = [r for r in rows if r["hollow"] and r not in containers]
    print(f"containers found hollow {sum(r['hollow'] for r in containers)} of {len(containers)} "
          f"(upright within 30 deg: {sum(r['hollow'] for r in upright)} of {len(upright)}); "
          f"other objects {len(false)} of {len(rows) - len(containers)}: "
          f"{sorted(r['family'] for r in false)}")
    for name, group in (("containers", [r for r in containers if r["hollow"]]),
                        ("other", false)):
        if group:
            before = np.mean([r["iou_before"] for r in group])
            after = np.mean([r["iou_after"] for r in group])
            print(f"{name}: voxel IoU {before:.3f} -> {after:.3f} ({len(group)} objects, "
                  f"{sum(r['iou_after'] < r['iou_before'] - 0.01 for r in group)} worse by > 0.01)")


def link_subset(rows: list, data: str, out: str) -> None:
    ids = sorted({r["scene"] for r in rows if r["hollow"]})
    os.makedirs(out)
    meta = json.load(open(os.path.join(data, "dataset.json")))
    for k, index in enumerate(ids):
        os.symlink(os.path.abspath(os.path.join(data, f"scene_{index:05d}")),
                   os.path.join(out, f"scene_{k:05d}"))
    meta["scenes"] = len(ids)
    json.dump(meta, open(os.path.join(out, "dataset.json"), "w"))
    print(f"{out}: {len(ids)} scenes {ids}")


def main() -> None:
    if sys.argv[1] == "--subset":
        link_subset(json.load(open(sys.argv[2])), sys.argv[3], sys.argv[4])
        return
    data, first, last, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    with Pool(2) as pool:
        rows = [r for rs in pool.map(probe_scene, [(data, i) for i in range(first, last)])
                for r in rs]
    json.dump(rows, open(out, "w"))
    summary(rows)


if __name__ == "__main__":
    main()
