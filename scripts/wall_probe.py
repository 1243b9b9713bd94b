"""Dev probe of the container wall thinning (perception/cavity.py, container_wall_voxels): for
every object the default backend finds hollow, the share of its seen points far from the
emptied inside (cavity.far_share) and its visual mesh's volume IoU with the true mesh and
volume ratio, hollowed with each wall thickness (0: the walls as completed).

    OMP_NUM_THREADS=1 .venv/bin/python scripts/wall_probe.py build/cav_dev 0 36 OUT.json [0,1.75,2,2.5]

The far-share guard is applied as the build applies it: an object over MAX_FAR_SHARE keeps
its walls at every thickness.
"""
import dataclasses
import json
import sys

import numpy as np

from real2sim.config import BuildConfig
from real2sim.eval.metrics import volumetric_iou
from real2sim.geometry.object import build_visual_mesh
from real2sim.perception import cavity

from probe_scenes import learned_scenes


def seen_far_share(obj, found) -> float:
    """cavity.far_share of the object's seen points against the air hollow_grid leaves."""
    _, _, air = cavity.cavity_voxels(obj.grid, obj.box, found)
    distance = cavity.distance_to_air(air.reshape(obj.grid.occupancy.shape))
    return cavity.far_share(distance, obj.grid, obj.box, obj.points_table)


def probe(data: str, lo: int, hi: int, walls: list[float]) -> list[dict]:
    cfg = BuildConfig()
    cfg = dataclasses.replace(cfg, perception=dataclasses.replace(cfg.perception,
                                                                  hollow_containers=False))
    rows = []
    for index, scene, view, result, table_from_world in learned_scenes(data, lo, hi, cfg):
        camera = result.table.table_from_cam[:3, 3]
        masks = view.masks.reshape(-1)
        for obj in result.objects:
            found = cavity.find_cavity(obj.points_table, camera, cfg.perception.completion_voxel_m,
                                       (obj.grid, obj.box))
            gt = int(np.bincount(masks[obj.pixel_indices]).argmax())
            if found is None or gt == 0:
                continue
            truth = scene.objects[gt - 1]
            mesh = truth.mesh.copy().apply_transform(np.linalg.inv(obj.box.table_from_box())
                                                     @ table_from_world @ truth.world_from_object)
            row = dict(scene=index, family=truth.family, kind=truth.kind,
                       far_share=seen_far_share(obj, found))
            for wall in walls:
                grid = cavity.hollow_grid(obj.grid, obj.box, found, obj.points_table, wall)
                visual, _ = build_visual_mesh(grid, cfg.mesh)
                row[f"iou_{wall}"] = volumetric_iou(visual, mesh)
                row[f"volume_ratio_{wall}"] = float(visual.volume / mesh.volume)
            print(json.dumps(row), flush=True)
            rows.append(row)
    return rows


def summary(rows: list[dict], walls: list[float]) -> dict:
    thinned = [r for r in rows if r["far_share"] <= cavity.MAX_FAR_SHARE]
    out = {"objects": len(rows), "thinned": len(thinned)}
    for wall in walls:
        out[str(wall)] = {
            "iou_mean": float(np.mean([r[f"iou_{wall}"] for r in rows])),
            "iou_mean_thinned": float(np.mean([r[f"iou_{wall}"] for r in thinned])),
            "volume_ratio_median_thinned": float(np.median([r[f"volume_ratio_{wall}"]
                                                            for r in thinned])),
            "worse_than_0.01": sum(r[f"iou_{wall}"] < r[f"iou_{walls[0]}"] - 0.01 for r in rows),
        }
    return out


if __name__ == "__main__":
    walls = [float(w) for w in sys.argv[5].split(",")] if len(sys.argv) > 5 else [0.0, 1.75, 2.0,
                                                                                  2.5]
    found = probe(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), walls)
    report = {"summary": summary(found, walls), "objects": found}
    print(json.dumps(report["summary"], indent=1))
    with open(sys.argv[4], "w") as handle:
        json.dump(report, handle, indent=1)
