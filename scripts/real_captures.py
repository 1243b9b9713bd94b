"""Build every real capture in ../shared/data/real and write docs/real_captures.md.

    .venv/bin/python scripts/real_captures.py [--data ../shared/data/real] [--backend geometric]

Per capture: objects found, validation verdict and drift, the distance from the observed
object points to the built collision geometry (mean / 95th percentile), the depth error of a
render from input_camera, and the build time. Previews go to
build/real/<backend>/<capture>/preview.png.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "real")
    parser.add_argument("--backend", default="geometric")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "real_captures.md")
    args = parser.parse_args()

    from real2sim.config import BuildConfig, merge_config
    from real2sim.pipeline import build_scene

    cfg = merge_config(BuildConfig(), {"backend": args.backend})
    rows = []
    for capture in sorted(p for p in args.data.iterdir() if (p / "color.png").is_file()):
        start = time.perf_counter()
        result = build_scene(capture / "color.png", capture / "depth.png",
                             ROOT / "build" / "real" / args.backend / capture.name, cfg,
                             camera=str(capture / "intrinsics.json"), overwrite=True)
        seconds = time.perf_counter() - start
        scene, fid = result.scene, result.scene["fidelity"]
        val = scene["validation"]
        rows.append(
            f"| {capture.name} | {len(scene['objects'])} | {'yes' if val['passed'] else 'NO'} | "
            f"{1000 * val['max_translation_m']:.2f} mm / {val['max_rotation_deg']:.2f} deg | "
            f"{1000 * fid['point_to_collision_mean_m']:.1f} / {1000 * fid['point_to_collision_p95_m']:.1f} mm | "
            f"{1000 * fid['depth_mae_m']:.1f} mm | {seconds:.1f} s |")
        print(rows[-1], flush=True)
    load = os.getloadavg()[0]
    text = "\n".join([
        "# Real captures through `real2sim build`",
        "",
        f"Produced by `.venv/bin/python scripts/real_captures.py --backend {args.backend}` on "
        f"{os.cpu_count()} cores (1-minute load {load:.1f} at the end; times are pessimistic "
        "when the load is above ~1; a rebuild of the same meshes reuses the CoACD cache, so "
        "set REAL2SIM_CACHE_DIR to an empty folder for cold times). Previews: "
        f"`build/real/{args.backend}/<capture>/preview.png`.",
        "",
        "| capture | objects | passes validation | max drift | points to collision geometry "
        "(mean / p95) | depth MAE of render | build time |",
        "|---|---|---|---|---|---|---|",
        *rows, ""])
    args.out.write_text(text)


if __name__ == "__main__":
    main()
