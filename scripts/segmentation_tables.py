"""Per-layout segmentation table of several `real2sim eval --out` files (docs/results.md,
"Support surface and segmentation"):

    .venv/bin/python scripts/segmentation_tables.py before=A.json geometric=B.json ...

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
    runs = []
    for arg in args:
        name, path = arg.split("=", 1)
        result = read_eval_json(path)
        (backend, entry), = result["backends"].items()
        runs.append((name, scene_groups(entry["scenes"])))
    order = [g for g in runs[0][1] if g not in ("seen objects", "held-out objects", "all")]
    order += ["seen objects", "held-out objects", "all"]
    head = "| group (scenes) | metric | " + " | ".join(n for n, _ in runs) + " |"
    print(head)
    print("|" + "---|" * (2 + len(runs)))
    for group in order:
        values = [metrics(g.get(group, [])) if g.get(group) else (np.nan,) * 5 for _, g in runs]
        n = len(runs[0][1].get(group, []))
        for m, metric in enumerate(METRICS):
            cells = " | ".join("-" if np.isnan(v[m]) else f"{v[m]:.2f}" for v in values)
            print(f"| {group + f' ({n})' if m == 0 else ''} | {metric} | {cells} |")


if __name__ == "__main__":
    main(sys.argv[1:])
