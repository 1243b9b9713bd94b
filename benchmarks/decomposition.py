"""Tune CoACD: time and quality of convex decomposition on realistic object meshes.

Shapes: marching-cubed occupancy grids at 4 mm voxels (box, cylinder, L bracket, cup, mug
with handle) made like the pipeline makes them (extract_mesh + make_watertight), and the YCB
scans in ../shared/data/meshes after repair_mesh_file + the same face budget (skipped when
absent). Every config runs on every shape pinned to one core, without the cache; times are
CPU seconds of that core (robust to other load on the machine).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/decomposition.py [--configs a,b] [--json out]

Prints a markdown table (shape, faces, config, seconds, parts, volume ratio, IoU) and a
per-config summary; docs/decomposition.md holds the numbers of the last tuning run.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before coacd loads its OpenMP runtime

import numpy as np  # noqa: E402

from real2sim.config import DecompositionConfig, MeshConfig  # noqa: E402
from real2sim.geometry.decompose import decompose_uncached  # noqa: E402
from real2sim.geometry.marching import extract_mesh  # noqa: E402
from real2sim.geometry.quality import measure_decomposition  # noqa: E402
from real2sim.geometry.repair import make_watertight, repair_mesh_file  # noqa: E402
from real2sim.types import OccupancyGrid  # noqa: E402

VOXEL_M = 0.004
MESH_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "meshes"
YCB = ["003_cracker_box", "005_tomato_soup_can", "006_mustard_bottle"]

BASE = DecompositionConfig(workers=1)
_TUNED = dict(preprocess_mode="off", resolution=500, mcts_iterations=60, mcts_max_depth=2,
              decimate=False, max_ch_vertex=128, max_convex_hull=64)
CONFIGS = {
    # The defaults before tuning (the project skeleton's values).
    "skeleton": dataclasses.replace(BASE, threshold=0.05, max_convex_hull=8, resolution=1000,
                                    mcts_iterations=100, mcts_max_depth=2, decimate=True,
                                    max_ch_vertex=64, real_metric=False),
    # Bounding-box-relative thresholds (CoACD's default metric), no practical part cap.
    "rel0.05": dataclasses.replace(BASE, **_TUNED, threshold=0.05, real_metric=False),
    "rel0.04": dataclasses.replace(BASE, **_TUNED, threshold=0.04, real_metric=False),
    # Threshold in metres: the same tolerance for a 5 cm and a 20 cm object.
    "metric3mm": dataclasses.replace(BASE, **_TUNED, threshold=0.003, real_metric=True),
    "metric2mm": dataclasses.replace(BASE, **_TUNED, threshold=0.002, real_metric=True),
}


def sdf_grid(sdf, half_extent_m: np.ndarray) -> OccupancyGrid:
    """Occupancy of a signed distance function (metres, < 0 inside) sampled at VOXEL_M
    voxel centres, with a one-voxel linear ramp so the 0.5 level is the true surface."""
    counts = np.ceil(2 * half_extent_m / VOXEL_M).astype(int) + 4
    origin = -(counts - 1) / 2 * VOXEL_M
    idx = np.indices(counts).reshape(3, -1).T
    points = origin + idx * VOXEL_M  # (G, 3) box frame
    occupancy = np.clip(0.5 - sdf(points) / VOXEL_M, 0.0, 1.0).reshape(counts)
    return OccupancyGrid(occupancy.astype(np.float32), origin, VOXEL_M)


def box_sdf(half):
    def sdf(p):
        q = np.abs(p) - half
        return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    return sdf


def cylinder_sdf(radius, half_height, centre=(0.0, 0.0, 0.0)):
    def sdf(p):
        p = p - np.asarray(centre)
        d = np.stack([np.linalg.norm(p[:, :2], axis=1) - radius, np.abs(p[:, 2]) - half_height], 1)
        return np.linalg.norm(np.maximum(d, 0), axis=1) + np.minimum(d.max(axis=1), 0)
    return sdf


def union(*sdfs):
    return lambda p: np.min([s(p) for s in sdfs], axis=0)


def subtract(a, b):
    return lambda p: np.maximum(a(p), -b(p))


def shifted(sdf, offset):
    return lambda p: sdf(p - np.asarray(offset))


def grid_shapes() -> dict[str, OccupancyGrid]:
    """Tabletop-like objects as occupancy grids in their box frames."""
    cup_outer = cylinder_sdf(0.04, 0.045)
    cup_inner = cylinder_sdf(0.034, 0.045, centre=(0, 0, 0.006))
    cup = subtract(cup_outer, shifted(cup_inner, (0, 0, 0.0)))
    handle = subtract(shifted(box_sdf(np.array([0.02, 0.006, 0.03])), (0.055, 0, 0)),
                      shifted(box_sdf(np.array([0.012, 0.02, 0.02])), (0.058, 0, 0)))
    bracket = union(shifted(box_sdf(np.array([0.06, 0.015, 0.01])), (0, 0, -0.03)),
                    shifted(box_sdf(np.array([0.01, 0.015, 0.04])), (-0.05, 0, 0)))
    return {
        "box 6x10x16 cm": sdf_grid(box_sdf(np.array([0.03, 0.05, 0.08])), np.array([0.03, 0.05, 0.08])),
        "cylinder r3.3 h10 cm": sdf_grid(cylinder_sdf(0.033, 0.05), np.array([0.033, 0.033, 0.05])),
        "L bracket 12x3x8 cm": sdf_grid(bracket, np.array([0.06, 0.015, 0.04])),
        "cup r4 h9 cm": sdf_grid(cup, np.array([0.04, 0.04, 0.045])),
        "mug with handle": sdf_grid(union(cup, handle), np.array([0.075, 0.04, 0.045])),
    }


def build_meshes() -> dict:
    mesh_cfg = MeshConfig()
    meshes = {name: make_watertight(extract_mesh(grid, mesh_cfg, name), mesh_cfg, name)
              for name, grid in grid_shapes().items()}
    for name in YCB:
        path = MESH_DIR / f"{name}.obj"
        if path.is_file():
            scan = repair_mesh_file(path)
            # The same face budget as a visual mesh (no smoothing: scans are smooth already).
            meshes[f"YCB {name}"] = make_watertight(scan, dataclasses.replace(
                mesh_cfg, smooth_iterations=0), name)
    return meshes


def run(configs: list[str]) -> list[dict]:
    # One core: CoACD starts threads even with OMP_NUM_THREADS=1; pinning makes the CPU
    # time the single-threaded time a pipeline worker sees.
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    rows = []
    meshes = build_meshes()
    for shape, mesh in meshes.items():
        for key in configs:
            start = time.process_time()
            parts, flags = decompose_uncached(mesh, CONFIGS[key], shape)
            seconds = time.process_time() - start  # CPU s on one core: immune to load
            quality = measure_decomposition(mesh, parts)
            rows.append({"shape": shape, "faces": len(mesh.faces), "config": key,
                         "seconds": seconds, "parts": len(parts), "flags": flags,
                         "volume_ratio": quality["volume_ratio"], "iou": quality["iou"]})
            r = rows[-1]
            print(f"| {shape} | {r['faces']} | {key} | {seconds:.2f} | {r['parts']} | "
                  f"{r['volume_ratio']:.3f} | {r['iou']:.3f} |", flush=True)
    return rows


def summarise(rows: list[dict], configs: list[str]) -> None:
    print("\n| config | total s | max s | worst ratio | worst IoU | shapes passing |")
    print("|---|---|---|---|---|---|")
    for key in configs:
        sel = [r for r in rows if r["config"] == key]
        ok = sum(abs(r["volume_ratio"] - 1) <= 0.10 and r["iou"] >= 0.9 for r in sel)
        worst_ratio = max(sel, key=lambda r: abs(r["volume_ratio"] - 1))["volume_ratio"]
        print(f"| {key} | {sum(r['seconds'] for r in sel):.1f} | "
              f"{max(r['seconds'] for r in sel):.2f} | {worst_ratio:.3f} | "
              f"{min(r['iou'] for r in sel):.3f} | {ok}/{len(sel)} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", default=",".join(CONFIGS),
                        help=f"comma-separated subset of {', '.join(CONFIGS)}")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = parser.parse_args(argv)
    configs = [c for c in args.configs.split(",") if c]
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown:
        print(f"unknown config(s) {unknown}; valid: {', '.join(CONFIGS)}", file=sys.stderr)
        return 2
    print("| shape | faces | config | seconds | parts | volume ratio | IoU |")
    print("|---|---|---|---|---|---|---|")
    rows = run(configs)
    summarise(rows, configs)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
