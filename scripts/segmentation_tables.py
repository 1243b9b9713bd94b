"""Per-layout segmentation table of several `real2sim eval --out` files (docs/results.md,
"Support surface and segmentation"):

    .venv/bin/python scripts/segmentation_tables.py [--first N] before=A.json geometric=B.json ...

One row per layout and object split, per run: precision, recall, mean mask IoU of the
MATCHED objects (the issue-11 target; the eval's own mask IoU counts misses as 0), mIoU@0.5
of boxes, and the share of scenes passing validation.
"""
import sys

import numpy as np

from real2sim.eval.report import read_eval_json

METRICS = ("Prec", "Rec", "mIoU match", "mIoU@0.5", "stable")


def scene_groups(records: list[dict]) -> dict[str, list[dict]]:
    groups: dict[str, list[dict]] = {}
    for r in records:
        groups.setdefault(str(r.get("layout", "?")), []).append(r)
    for r in records:
        split = "held-out objects" if r.get("split") == "heldout" else "seen objects"
        groups.setdefault(split, []).append(r)
    groups["all"] = list(records)
    return groups


def metrics(records: list[dict]) -> tuple[float, ...]:
    n_pred = sum(r["n_pred"] for r in records)
    n_gt = sum(r["n_gt"] for r in records)
    n_matched = sum(r["n_matched"] for r in records)
    objects = [o for r in records for o in r["objects"]]
    matched = [o["mask_iou"] for o in objects if o.get("pred") is not None]
    boxes = [o["box_iou"] for o in objects]
    stable = [r["physics"]["passed"] is True for r in records]
    return (n_matched / n_pred if n_pred else np.nan, n_matched / n_gt if n_gt else np.nan,
            float(np.mean(matched)) if matched else np.nan,
            float(np.mean(np.asarray(boxes) >= 0.5)) if boxes else np.nan,
            float(np.mean(stable)) if stable else np.nan)


def main(args: list[str]) -> None:
    first = None
    if args[:1] == ["--first"]:  # only the scenes every run has: the first N by scene id
        first, args = int(args[1]), args[2:]
    runs = []
    for arg in args:
        name, path = arg.split("=", 1)
        result = read_eval_json(path)
        (backend, entry), = result["backends"].items()
        scenes = sorted(entry["scenes"], key=lambda r: r["scene"])[:first]
        runs.append((name, scene_groups(scenes)))
    order = [g for g in runs[0][1] if g not in ("seen objects", "held-out objects", "all")]
    order += ["seen objects", "held-out objects", "all"]
    names = " / ".join(n for n, _ in runs)
    print("| group (scenes) | " + " | ".join(f"{m} ({names})" for m in METRICS) + " |")
    print("|" + "---|" * (1 + len(METRICS)))
    for group in order:
        values = [metrics(g[group]) if g.get(group) else (np.nan,) * len(METRICS)
                  for _, g in runs]
        cells = [" / ".join("-" if np.isnan(v[m]) else f"{v[m]:.2f}" for v in values)
                 for m in range(len(METRICS))]
        print(f"| {group} ({len(runs[0][1].get(group, []))}) | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
