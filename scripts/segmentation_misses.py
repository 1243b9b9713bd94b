"""Dev check of segmentation, perception only: every gt object and every unmatched prediction,
and why a gt object was missed.

    .venv/bin/python scripts/segmentation_misses.py DATA N OUT.json [KEY=VALUE ...]
    .venv/bin/python scripts/segmentation_misses.py --summary OUT.json [OUT2.json ...]

Predicted labels against masks.png, matched one-to-one by mask IoU > 0.3 (gt objects of 50+
valid pixels). A missed gt object is "unlabelled" (under 30 % of its pixels in any object),
"merged" (the prediction covering most of it is under 60 % this object) or "split". An
unmatched prediction is a false object "on" the background or on an object (a piece of a
split one). The summary prints precision, recall and matched mask IoU per layout.
KEY=VALUE pairs set PerceptionConfig fields (e.g. crease_join=learned; numbers as numbers).
"""
import sys, json, collections, numpy as np
from real2sim.synth.dataset import load_dataset
from real2sim.config import PerceptionConfig
from real2sim.perception.geometric import perceive_geometric
from real2sim.types import RGBDFrame
from scipy.optimize import linear_sum_assignment

def match_masks(gt, pred, valid, sensed):
    """(gt ids of 50+ sensed pixels (the input's valid depth), predicted ids, their mask IoU
    matrix over valid pixels (those perception labelled: sensed, or filled by
    perception/dropout.py), {gt row: pred column} matched one-to-one with IoU > 0.3)."""
    gids = [g for g in np.unique(gt[sensed]) if g > 0 and (gt[sensed] == g).sum() >= 50]
    pids = [p for p in np.unique(pred) if p > 0]
    iou = np.zeros((len(gids), len(pids)))
    for a, g in enumerate(gids):
        gm = (gt == g) & valid
        for b, p in enumerate(pids):
            pm = (pred == p) & valid
            iou[a, b] = (gm & pm).sum() / max((gm | pm).sum(), 1)
    rr, cc = linear_sum_assignment(-iou) if iou.size else ([], [])
    return gids, pids, iou, {a: b for a, b in zip(rr, cc) if iou[a, b] > 0.3}


def main():
    ds = load_dataset(sys.argv[1]); n = int(sys.argv[2]); out = sys.argv[3]
    overrides = {}
    for item in sys.argv[4:]:
        key, value = item.split('=', 1)
        overrides[key] = json.loads(value) if value[:1].isdigit() or value in ('true', 'false') else value
    cfg = PerceptionConfig(**overrides)
    rows = []
    for i in range(n):
        sc = ds.load_scene(i); v = sc.views[0]
        frame = RGBDFrame(color=v.color, depth_m=v.depth_m, intrinsics=v.intrinsics)
        try:
            r = perceive_geometric(frame, cfg, complete=False)
            pred = r.labels.reshape(-1)
        except Exception as e:
            print(i, 'ERR', e); continue
        gt = v.masks.reshape(-1); valid = pred >= 0
        gids, pids, iou, matched = match_masks(gt, pred, valid, v.depth_m.reshape(-1) > 0)
        for a, g in enumerate(gids):
            gm = (gt == g) & valid
            obj = sc.objects[g - 1] if g - 1 < len(sc.objects) else None
            lab = pred[gm]
            cover = (lab > 0).mean()
            row = dict(scene=i, layout=sc.layout, gt=int(g), px=int(gm.sum()), cover=float(cover),
                       thin=bool(getattr(obj, 'thin', False)), split=getattr(obj, 'split', ''),
                       kind=getattr(obj, 'kind', ''), matched=a in matched,
                       iou=float(iou[a, matched[a]]) if a in matched else 0.0)
            if a not in matched:
                if cover < 0.3:
                    row['why'] = 'unlabelled'
                else:
                    vals, cnt = np.unique(lab[lab > 0], return_counts=True)
                    p = vals[cnt.argmax()]
                    pm = (pred == p) & valid
                    share = (gt[pm] == g).mean()
                    row['why'] = 'merged' if share < 0.6 else 'split'
            rows.append(row)
        for b, p in enumerate(pids):
            if b not in matched.values():
                pm = (pred == p) & valid
                g = np.bincount(gt[pm]).argmax()
                rows.append(dict(scene=i, layout=sc.layout, pred=int(p), px=int(pm.sum()), false=True,
                                 on=('background' if g == 0 else 'object')))
        print(i, sc.layout, flush=True)
    json.dump(rows, open(out, 'w'))

def summary(paths):
    for path in paths:
        rows = json.load(open(path))
        gt = [r for r in rows if 'gt' in r]
        fp = [r for r in rows if r.get('false')]
        out = []
        for lay in ['sparse', 'clutter', 'stack', 'bin', 'edge', None]:
            g = [r for r in gt if lay is None or r['layout'] == lay]
            p = [r for r in fp if lay is None or r['layout'] == lay]
            m = sum(r['matched'] for r in g)
            why = collections.Counter(r.get('why') for r in g if not r['matched'])
            out.append(f"{lay or 'all'}: P {m / max(m + len(p), 1):.3f} R {m / max(len(g), 1):.3f} "
                       f"mIoU {sum(r['iou'] for r in g if r['matched']) / max(m, 1):.3f} "
                       f"(gt {len(g)}, false {len(p)}, missed {dict(why)})")
        print(path, *out, sep='\n  ')


if __name__ == '__main__':
    summary(sys.argv[2:]) if sys.argv[1] == '--summary' else main()
