"""The stability table of docs/results.md: per synthetic layout and on the real captures.

    .venv/bin/python scripts/stability_eval.py DATA [--real ../shared/data/real] [--limit N]
        [--out build/stability.json] [--config configs/eval.toml]

Builds every scene of DATA (a `real2sim synth` data set) from its first view through
`real2sim.eval` (--backend, default the config's: the build default), then every real
capture through `build_scene` with that backend, and prints
one markdown row per layout: scenes, share passing validation, worst drift in the settle check,
largest repair displacement from the photographed pose, scenes repaired, median matched-centre
error, median yaw error of matched asymmetric objects with a non-square footprint (and how many
are within issue 13's 5 deg), the primitive-choice rate and collision volume IoU of the
gt boxes and cylinders, and how many scenes also stand under MuJoCo's default options.
Works on any checkout (fields a checkout does not write are shown as "-"), so the same script
measures before and after.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PRIMITIVE_FAMILIES = {"box": "box", "cylinder": "cylinder"}  # gt family/kind -> its primitive


def _scene_stats(scene: dict) -> dict:
    """What one scene.json says about stability, repair and collision geometry."""
    val = scene["validation"]
    moved = [o.get("repair", {}).get("translation_m", 0.0) for o in scene["objects"]]
    turned = [o.get("repair", {}).get("rotation_deg", 0.0) for o in scene["objects"]]
    return {"passed": bool(val["passed"]), "drift_m": val["max_translation_m"],
            "drift_deg": val["max_rotation_deg"],
            "repaired": bool(val.get("repaired", False)),
            "repair_m": max(moved, default=0.0), "repair_deg": max(turned, default=0.0),
            "from_photo_m": max((o.get("displacement_from_photo", {}).get("translation_m", 0.0)
                                 for o in scene["objects"]), default=0.0),
            "collision": {o["name"]: o.get("collision", {}).get("type", "mesh")
                          for o in scene["objects"]},
            "fit": {o["name"]: o.get("collision", {}).get("fit") for o in scene["objects"]},
            "flags": {o["name"]: o.get("flags", []) for o in scene["objects"] if o.get("flags")},
            # None when the check did not run (validation.default_options off)
            "default_options": val.get("default_options", {}).get("passed"),
            "depth_noise_m": scene["table"].get("depth_noise_m")}


def _gt_kinds(data: Path) -> dict[str, dict[str, str]]:
    """scene id -> gt object name -> 'box' / 'cylinder' / '' (the primitive that fits it)."""
    kinds = {}
    for path in sorted(data.glob("scene_*/scene.json")):
        objects = json.loads(path.read_text())["objects"]
        kinds[path.parent.name] = {
            o["name"]: PRIMITIVE_FAMILIES.get(o.get("family"), PRIMITIVE_FAMILIES.get(o["kind"], ""))
            for o in objects}
    return kinds


def _capture_candidates() -> list:
    """Every primitive candidate list fitted from now on (geometry.primitives), appended in
    fitting order: what each object's other kinds scored, for tuning acceptance rules."""
    from real2sim.geometry import primitives

    captured: list = []
    fit_all = primitives.primitive_candidates

    def capturing(*args, **kwargs):
        found = fit_all(*args, **kwargs)
        captured.append(found)
        return found

    primitives.primitive_candidates = capturing
    return captured


def _candidates_of(scene: dict, captured: list) -> dict:
    """object name -> [{kind, rms_m, observed_median_m, observed_p90_m, volume_error}] of the
    candidate list whose best fit is the one scene.json records for it."""
    found = {}
    for obj in scene["objects"]:
        fit = obj.get("collision", {}).get("fit")
        for candidates in captured if fit else []:
            if any(c.kind == fit["kind"] and abs(c.rms_m - fit["rms_m"]) < 2e-6
                   and abs(c.volume_error - fit["volume_error"]) < 2e-6 for c in candidates):
                found[obj["name"]] = [
                    {"kind": c.kind, "rms_m": round(c.rms_m, 6),
                     "volume_error": round(c.volume_error, 6),
                     "observed_median_m": round(c.observed_median_m, 6),
                     "observed_p90_m": round(c.observed_p90_m, 6)} for c in candidates]
                break
    return found


def run_synthetic(data: Path, cfg, limit: int | None, out: Path | None = None,
                  layouts: list[str] | None = None, eval_out: Path | None = None) -> list[dict]:
    from real2sim.eval.runner import evaluate_dataset
    from real2sim.pipeline import build_scene_from_frame

    builds: list[dict] = []
    stream = open(Path(out).with_suffix(".jsonl"), "w") if out else None

    captured = _capture_candidates()

    def build_fn(frame, build_cfg):
        captured.clear()
        result = build_scene_from_frame(frame, build_cfg, out_dir=None)
        builds.append(_scene_stats(result.scene))
        builds[-1]["candidates"] = _candidates_of(result.scene, captured)
        if stream:  # one line per build, so a long run can be read before it ends
            stream.write(json.dumps(builds[-1]) + "\n")
            stream.flush()
        return result

    result = evaluate_dataset(data, [cfg.backend], cfg=cfg, limit=limit, build_fn=build_fn,
                              layouts=layouts, out_json=eval_out)
    records = result["backends"][cfg.backend]["scenes"]
    kinds = _gt_kinds(data)
    rows, b = [], 0
    for record in records:
        stats = {"passed": False, "drift_m": float("nan"), "drift_deg": float("nan"),
                 "repaired": False, "repair_m": 0.0, "repair_deg": 0.0, "collision": {}}
        if record["error"] is None:
            stats, b = builds[b], b + 1
        stats.update(layout=record["layout"], split=record["split"], scene=record["scene"],
                     error=record["error"],
                     center_errors=[o["center_error_m"] for o in record["objects"]
                                    if o["center_error_m"] is not None],
                     yaw_errors=[o["yaw_error_deg"] for o in record["objects"]
                                 if o.get("yaw_error_deg") is not None],
                     primitive_gt=[(kinds[record["scene"]][o["gt"]],
                                    stats["collision"].get(o["pred"], "missed"),
                                    o["volumetric_iou"], stats.get("fit", {}).get(o["pred"]),
                                    o["pred"])
                                   for o in record["objects"] if kinds[record["scene"]][o["gt"]]],
                     # matched objects that are neither box nor cylinder, with what was written
                     other_gt=[(stats["collision"].get(o["pred"], "missed"), o["volumetric_iou"],
                                o["pred"])
                               for o in record["objects"]
                               if not kinds[record["scene"]][o["gt"]] and o["pred"] is not None])
        rows.append(stats)
    return rows


def run_real(real: Path, cfg) -> list[dict]:
    from real2sim.pipeline import build_scene

    rows = []
    for capture in sorted(p for p in real.iterdir() if (p / "color.png").is_file()):
        result = build_scene(capture / "color.png", capture / "depth.png",
                             ROOT / "build" / "stability_real" / capture.name, cfg,
                             camera=str(capture / "intrinsics.json"), overwrite=True)
        stats = _scene_stats(result.scene)
        stats.update(layout=f"real: {capture.name}", split="real", center_errors=[],
                     yaw_errors=[], primitive_gt=[], other_gt=[])
        rows.append(stats)
    return rows


def _fmt(values: list[float], scale: float, fmt: str = "{:.1f}") -> str:
    values = [v for v in values if v == v]
    return fmt.format(scale * max(values)) if values else "-"


def table(rows: list[dict]) -> str:
    lines = ["| group | scenes | pass | worst drift mm / deg | worst repair mm / deg | repaired "
             "| centre err median mm | yaw err median deg (within 5) | primitive (box+cyl) "
             "| vol IoU of those | primitive on other shapes | stands under MuJoCo's defaults |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    groups = sorted({r["layout"] for r in rows}, key=lambda g: (g.startswith("real"), g))
    for group in groups + ["all synthetic"]:
        sel = [r for r in rows if r["layout"] == group or
               (group == "all synthetic" and r["split"] != "real")]
        errors = [e for r in sel for e in r["center_errors"]]
        prim = [p for r in sel for p in r["primitive_gt"]]
        chosen = [p for p in prim if p[1] == p[0]]
        ious = [p[2] for p in chosen if p[2] is not None]
        centre = f"{1000 * statistics.median(errors):.1f}" if errors else "-"
        yaws = [e for r in sel for e in r.get("yaw_errors", [])]
        yaw = (f"{statistics.median(yaws):.1f} ({sum(e <= 5.0 for e in yaws)}/{len(yaws)})"
               if yaws else "-")
        iou = f"{statistics.mean(ious):.2f}" if ious else "-"
        others = [p for r in sel for p in r.get("other_gt", [])]
        wrong = sum(p[0] not in ("mesh", "missed") for p in others)
        checked = [r["default_options"] for r in sel if r.get("default_options") is not None]
        defaults = f"{sum(checked)}/{len(checked)}" if checked else "-"
        lines.append(
            f"| {group} | {len(sel)} | {sum(r['passed'] for r in sel)}/{len(sel)} | "
            f"{_fmt([r['drift_m'] for r in sel], 1000)} / {_fmt([r['drift_deg'] for r in sel], 1)} | "
            f"{_fmt([r['repair_m'] for r in sel], 1000)} / {_fmt([r['repair_deg'] for r in sel], 1)} | "
            f"{sum(r['repaired'] for r in sel)} | {centre} | {yaw} | {len(chosen)}/{len(prim)} | {iou} "
            f"| {wrong}/{len(others)} | {defaults} |")
    return "\n".join(lines)


def _shared_real() -> Path:
    """../shared/data/real next to this checkout, else next to the main checkout of a worktree."""
    import subprocess
    here = ROOT.parent / "shared" / "data" / "real"
    if here.is_dir():
        return here
    common = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--git-common-dir"],
                            capture_output=True, text=True).stdout.strip()
    return (ROOT / common).resolve().parent.parent / "shared" / "data" / "real" if common else here


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("data", type=Path)
    parser.add_argument("--real", type=Path, default=None,
                        help="default: ../shared/data/real of this checkout, or of the main "
                             "checkout when this is a git worktree")
    parser.add_argument("--limit", type=int, default=None)
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "eval.toml")
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "stability.json")
    parser.add_argument("--no-real", action="store_true")
    parser.add_argument("--backend", default=None, help="default: the config's backend")
    parser.add_argument("--eval-out", type=Path, default=None,
                        help="also write the `real2sim eval` JSON of the same builds here")
    parser.add_argument("--layout", action="append", default=None,
                        help="only the scenes of this layout (repeatable; default all)")
    args = parser.parse_args()

    import dataclasses

    from real2sim.config import load_config
    cfg = load_config(args.config)
    backend = args.backend or cfg.backend
    cfg = dataclasses.replace(cfg, backend=backend)
    start = time.perf_counter()
    real = args.real or _shared_real()
    rows = run_synthetic(args.data, cfg, args.limit, args.out, args.layout, args.eval_out)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1, default=str))  # kept if the real part fails
    if not args.no_real:
        rows += run_real(real, dataclasses.replace(load_config(None), backend=backend))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1, default=str))
    print(table(rows))
    print(f"\n{len(rows)} builds in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
