"""Dev check: per-layout figures of `real2sim eval` JSON files, issue 12's margins, changed scenes.

    .venv/bin/python scripts/layout_table.py E.json [E2.json ...]
    .venv/bin/python scripts/layout_table.py --margin LEARNED.json GEOMETRIC.json
    .venv/bin/python scripts/layout_table.py --changed BEFORE.json AFTER.json

Per layout and over all scenes: DHD mm (mean over scenes with a value), volume IoU (mean over
gt objects, missed ones 0), scenes passing validation, the evaluator's precision and recall
(pooled counts). --margin: the learned backend's volume IoU over the geometric one's and its
DHD change (issue 12's +0.10 / -20 % bar). --changed: the scenes whose DHD or predicted object
count differ, with both DHDs. Each file holds one backend (`--eval-out` of
scripts/stability_eval.py).
"""
import collections
import json
import sys

LAYOUTS = ("sparse", "clutter", "stack", "bin", "edge", "all")


def scenes_of(path: str) -> list[dict]:
    backends = json.load(open(path))["backends"]
    return next(iter(backends.values()))["scenes"]


def layout_figures(scenes: list[dict]) -> dict[str, tuple[float, float, int, float, float]]:
    """layout -> (DHD mm, volume IoU, stable scenes, precision, recall)."""
    groups = collections.defaultdict(list)
    for scene in scenes:
        groups[scene["layout"]].append(scene)
        groups["all"].append(scene)
    out = {}
    for layout, group in groups.items():
        dhd = [s["dhd_m"] for s in group if s["dhd_m"] is not None]
        objects = [o for s in group for o in s["objects"]]
        matched = sum(s["n_matched"] for s in group)
        out[layout] = (1000 * sum(dhd) / max(len(dhd), 1),
                       sum(o["volumetric_iou"] or 0.0 for o in objects) / max(len(objects), 1),
                       sum(bool(s["physics"]["passed"]) for s in group),
                       matched / max(sum(s["n_pred"] for s in group), 1),
                       matched / max(sum(s["n_gt"] for s in group), 1))
    return out


def main(argv: list[str]) -> None:
    if argv[0] == "--margin":
        learned, geometric = (layout_figures(scenes_of(p)) for p in argv[1:3])
        for layout in LAYOUTS:
            if layout in learned and layout in geometric:
                (dhd_l, iou_l, *_), (dhd_g, iou_g, *_) = learned[layout], geometric[layout]
                print(f"{layout:8s} volume IoU {iou_l - iou_g:+.4f}  DHD "
                      f"{100 * (dhd_l / dhd_g - 1):+.1f} %")
    elif argv[0] == "--changed":
        before, after = (scenes_of(p) for p in argv[1:3])
        for a, b in zip(before, after):
            if a["dhd_m"] != b["dhd_m"] or a["n_pred"] != b["n_pred"]:
                print(a["scene"], a["layout"], f"DHD {1000 * (a['dhd_m'] or 0):.2f} -> "
                      f"{1000 * (b['dhd_m'] or 0):.2f} mm, objects {a['n_pred']} -> {b['n_pred']}")
    else:
        for path in argv:
            print(path)
            for layout, (dhd, iou, stable, prec, rec) in sorted(
                    layout_figures(scenes_of(path)).items(),
                    key=lambda item: LAYOUTS.index(item[0]) if item[0] in LAYOUTS else 99):
                print(f"  {layout:8s} DHD {dhd:6.2f} mm  volume IoU {iou:.4f}  stable {stable}  "
                      f"P {prec:.3f}  R {rec:.3f}")


if __name__ == "__main__":
    main(sys.argv[1:])
