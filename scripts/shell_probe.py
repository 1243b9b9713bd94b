"""Dev probe of geometry/shell.py against CoACD on the containers the default backend hollows:
volume IoU of the parts with the visual mesh and with the true mesh, the share of the visual's
inside (its convex hull minus itself) the parts fill, the time, and a ball dropped over the
opening (static parts, gravity along the axis).

    OMP_NUM_THREADS=1 .venv/bin/python scripts/shell_probe.py build/cav_dev 0 36 OUT.json

build/cav_dev: `scripts/cavity_probe.py --subset` (train-split scenes with a hollowed object).
"""
import json
import sys
import time

import mujoco
import numpy as np

from real2sim.config import BuildConfig
from real2sim.eval.metrics import inside_mesh, volumetric_iou
from real2sim.geometry.decompose import decompose_uncached
from real2sim.geometry.object import build_visual_mesh
from real2sim.geometry.shell import shell_parts

from probe_scenes import learned_scenes

BALL_M = 0.012


def inside_filled(visual, parts) -> float:
    """Share of the visual's convex hull outside the visual that the parts cover."""
    points = np.random.default_rng(0).uniform(*visual.bounds, size=(20000, 3))
    empty = points[inside_mesh(points, [visual.convex_hull], True) & ~inside_mesh(points, [visual])]
    return float(inside_mesh(empty, parts, True).mean()) if len(empty) else 0.0


def drop(parts, centre, axis, height_m: float) -> tuple[float, float]:
    """(depth below the rim plane, distance from the axis) where a ball dropped height_m over
    the rim's centre comes to rest after 2 s (or falls to)."""
    spec = mujoco.MjSpec()
    spec.option.gravity = (-9.81 * axis).tolist()
    spec.option.cone, spec.option.impratio = mujoco.mjtCone.mjCONE_ELLIPTIC, 10
    for i, part in enumerate(parts):
        spec.add_mesh(name=f"m{i}", uservert=np.asarray(part.vertices).reshape(-1).tolist())
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"m{i}")
    ball = spec.worldbody.add_body(name="ball", pos=(centre + height_m * axis).tolist())
    ball.add_freejoint()
    ball.explicitinertial, ball.mass, ball.inertia = True, 0.02, [0.4 * 0.02 * BALL_M ** 2] * 3
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[BALL_M, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(1000):
        mujoco.mj_step(model, data)
    rel = data.body("ball").xpos - centre
    depth = -float(rel @ axis)
    return depth, float(np.linalg.norm(rel + depth * axis))


def probe(data: str, lo: int, hi: int) -> list[dict]:
    cfg = BuildConfig()
    rows = []
    for index, scene, view, result, table_from_world in learned_scenes(data, lo, hi, cfg):
        masks = view.masks.reshape(-1)
        for obj in result.objects:
            if obj.hollow_axis is None:
                continue
            box_from_table = np.linalg.inv(obj.box.table_from_box())
            centre = box_from_table[:3, :3] @ obj.hollow_axis[0] + box_from_table[:3, 3]
            axis = box_from_table[:3, :3] @ obj.hollow_axis[1]
            visual, _ = build_visual_mesh(obj.grid, cfg.mesh)
            t0 = time.perf_counter()
            coacd, _ = decompose_uncached(visual, cfg.decomposition)
            t1 = time.perf_counter()
            shell = shell_parts(visual, obj.grid, centre, axis, cfg.collision.shell_max_parts,
                                cfg.decomposition.max_ch_vertex)
            t2 = time.perf_counter()
            gt = int(np.bincount(masks[obj.pixel_indices]).argmax())
            truth = None
            row = dict(scene=index, family=None, time_coacd_s=t1 - t0, time_shell_s=t2 - t1)
            if gt:
                truth = scene.objects[gt - 1]
                row["family"] = truth.family
                truth = truth.mesh.copy().apply_transform(
                    box_from_table @ table_from_world @ truth.world_from_object)
            for name, parts in (("coacd", coacd), ("shell", shell)):
                row[f"parts_{name}"] = len(parts)
                row[f"iou_visual_{name}"] = volumetric_iou(parts, visual, convex_parts_a=True)
                row[f"iou_truth_{name}"] = (volumetric_iou(parts, truth, convex_parts_a=True)
                                            if truth is not None else None)
                row[f"inside_filled_{name}"] = inside_filled(visual, parts)
                for height in (0.02, 0.05):
                    row[f"drop{int(height * 100)}cm_{name}"] = drop(parts, centre, axis, height)
            print(json.dumps(row), flush=True)
            rows.append(row)
    return rows


def summary(rows: list[dict]) -> dict:
    # the axis misses the object where a partial segment was hollowed: the ball falls through
    # both sets of parts on the axis; those are left out of the drop counts
    through = [r for r in rows if all(r[f"drop5cm_{n}"][0] > 1 and r[f"drop5cm_{n}"][1] < 1e-3
                                      for n in ("coacd", "shell"))]
    containers = [r for r in rows if r["family"] in ("bowl_pan", "mug_cup", "plate")
                  and r not in through]
    out = {"objects": len(rows), "containers_axis_inside": len(containers)}
    for name in ("coacd", "shell"):
        out[name] = {
            "parts_mean": float(np.mean([r[f"parts_{name}"] for r in rows])),
            "time_mean_s": float(np.mean([r[f"time_{name}_s"] for r in rows])),
            "iou_visual_mean": float(np.mean([r[f"iou_visual_{name}"] for r in rows])),
            "iou_truth_mean": float(np.mean([r[f"iou_truth_{name}"] for r in rows
                                             if r[f"iou_truth_{name}"] is not None])),
            "inside_filled_mean": float(np.mean([r[f"inside_filled_{name}"] for r in rows])),
            "closer_to_visual": sum(r[f"iou_visual_{name}"] >= r[f"iou_visual_{other}"]
                                    for r in rows for other in ("coacd", "shell") if other != name),
        }
        for height in ("2cm", "5cm"):
            held = [r for r in containers if 0.005 < r[f"drop{height}_{name}"][0] < 1.0]
            out[name][f"ball_held_{height}"] = len(held)
    return out


if __name__ == "__main__":
    found = probe(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
    report = {"summary": summary(found), "objects": found}
    print(json.dumps(report["summary"], indent=1))
    with open(sys.argv[4], "w") as handle:
        json.dump(report, handle, indent=1)
