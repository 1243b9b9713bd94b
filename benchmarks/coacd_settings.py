"""CoACD settings measured on the meshes the default build really decomposes.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/coacd_settings.py build/heldout_layouts \
        --scenes 1,2,6,11,12,16,17,21,22,26,27,31 [--variants base,m30r300] [--meshes M.npz]

Builds each scene's objects with the default backend (first view), keeps the visual meshes
that go to CoACD (no accepted primitive, not a single hull), caches them in --meshes, then
runs CoACD on all of them under each variant (DecompositionConfig fields changed from the
defaults of this checkout) and prints one JSON line per variant: CPU seconds in all (this
process, one OpenMP thread), mean and worst volume IoU of the parts' union with the mesh,
mean and worst volume ratio (geometry/quality.measure_decomposition), and the parts.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

VARIANTS = {  # relative to the defaults of session 8 (resolution 500, 60 MCTS iterations)
    "default": {},  # this checkout's defaults
    "base": {"resolution": 500, "mcts_iterations": 60},
    "mcts30": {"resolution": 500, "mcts_iterations": 30},
    "res300": {"resolution": 300, "mcts_iterations": 60},
    "depth1": {"resolution": 500, "mcts_iterations": 60, "mcts_max_depth": 1},
    "hull12": {"resolution": 500, "mcts_iterations": 60, "max_convex_hull": 12},
    "thr0.1": {"resolution": 500, "mcts_iterations": 60, "threshold": 0.1},
    "m20r300": {"resolution": 300, "mcts_iterations": 20},
    "m30r300": {"resolution": 300, "mcts_iterations": 30},
    "m40r300": {"resolution": 300, "mcts_iterations": 40},
    "m30r200": {"resolution": 200, "mcts_iterations": 30},
    # session 16, relative to the defaults since session 9 (resolution 300, 40 iterations)
    "nodes10": {"mcts_nodes": 10},
    "depth1": {"mcts_max_depth": 1},
    "thr0.1": {"threshold": 0.1},
    "hull8": {"max_convex_hull": 8},
    "faces1000": {"_faces": 1000},  # the mesh quadric-decimated to 1000 faces for CoACD only
    "faces1000_nodes10": {"_faces": 1000, "mcts_nodes": 10},
}


def collect_meshes(data: Path, scenes: list[int], out: Path) -> None:
    from real2sim.config import BuildConfig
    from real2sim.geometry.decompose import single_hull
    from real2sim.geometry.object import build_visual_mesh
    from real2sim.geometry.primitives import fit_primitive
    from real2sim.io.frame import load_frame
    from real2sim.pipeline import resolve_backend
    cfg = BuildConfig()
    store = {}
    for i in scenes:
        view = data / f"scene_{i:05d}" / "view_00"
        frame = load_frame(view / "color.png", view / "depth.png", str(view / "camera.json"),
                           None, cfg.input)
        for k, obj in enumerate(resolve_backend(cfg.backend)(frame, cfg).objects):
            mesh, _ = build_visual_mesh(obj.grid, cfg.mesh)
            fit = fit_primitive(mesh, cfg.collision, None)
            if (fit is not None and fit.accepted) or single_hull(mesh, cfg.decomposition):
                continue
            store[f"s{i}_o{k}_v"], store[f"s{i}_o{k}_f"] = mesh.vertices, mesh.faces
    np.savez(out, **store)


def measure(meshes: Path, variant: str) -> dict:
    from real2sim.geometry.repair import simplify_mesh  # open3d first: it breaks after coacd
    import coacd
    import trimesh
    from real2sim.config import DecompositionConfig
    from real2sim.geometry.decompose import coacd_arguments, parts_from_coacd
    from real2sim.geometry.quality import measure_decomposition
    coacd.set_log_level("error")
    changes = dict(VARIANTS[variant])
    faces = changes.pop("_faces", 0)
    cfg = dataclasses.replace(DecompositionConfig(), **changes)
    data = np.load(meshes)
    names = sorted({k[:-2] for k in data.files})
    cpu, ious, ratios, parts_total = 0.0, [], [], 0
    for name in names:
        mesh = trimesh.Trimesh(data[name + "_v"], data[name + "_f"], process=False)
        start = time.process_time()
        given = simplify_mesh(mesh, faces) if faces else mesh  # timed: the build would pay it
        raw = coacd.run_coacd(coacd.Mesh(given.vertices, given.faces), **coacd_arguments(cfg))
        cpu += time.process_time() - start
        parts = parts_from_coacd([(np.asarray(v), np.asarray(f)) for v, f in raw],
                                 cfg.max_ch_vertex)
        quality = measure_decomposition(mesh, parts)
        ious.append(quality["iou"])
        ratios.append(quality["volume_ratio"])
        parts_total += len(parts)
    return {"variant": variant, "objects": len(names), "cpu_s": round(cpu, 1),
            "iou_mean": round(float(np.mean(ious)), 4), "iou_min": round(float(np.min(ious)), 4),
            "ratio_mean": round(float(np.mean(ratios)), 4),
            "ratio_max": round(float(np.max(ratios)), 4), "parts": parts_total}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data", type=Path)
    parser.add_argument("--scenes", default="1,2,6,11,12,16,17,21,22,26,27,31")
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--meshes", type=Path, default=Path("build/coacd_meshes.npz"))
    args = parser.parse_args()
    if not args.meshes.exists():
        args.meshes.parent.mkdir(parents=True, exist_ok=True)
        collect_meshes(args.data, [int(s) for s in args.scenes.split(",")], args.meshes)
    for variant in args.variants.split(","):
        print(json.dumps(measure(args.meshes, variant)), flush=True)


if __name__ == "__main__":
    main()
