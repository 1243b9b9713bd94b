"""Dev check of segmentation, perception only, per layout: predicted labels against masks.png
matched one-to-one by mask IoU > 0.3 (not the eval's centre matching).

    .venv/bin/python scripts/segmentation_quick.py DATA N [MODE CHECKPOINT]
"""
import sys, json, collections, numpy as np
from real2sim.synth.dataset import load_dataset
from real2sim.config import PerceptionConfig, merge_config
from real2sim.perception.geometric import perceive_geometric
from real2sim.types import RGBDFrame
from segmentation_misses import match_masks
ds = load_dataset(sys.argv[1]); n = int(sys.argv[2]); mode = sys.argv[3] if len(sys.argv) > 3 else "geometric"
cue = None
if mode != "geometric":
    from real2sim.model.segment_learned import LearnedEdgeCue
    cue = LearnedEdgeCue(sys.argv[4], mode)
stats = collections.defaultdict(lambda: [0, 0, 0, []])
for i in range(n):
    sc = ds.load_scene(i); v = sc.views[0]
    frame = RGBDFrame(color=v.color, depth_m=v.depth_m, intrinsics=v.intrinsics)
    try:
        r = perceive_geometric(frame, PerceptionConfig(), complete=False, edge_keep=cue)
        pred = r.labels.reshape(-1)
    except Exception as e:
        print(i, sc.layout, 'ERR', e); pred = np.zeros(v.masks.size, int)
    gt = v.masks.reshape(-1); valid = v.depth_m.reshape(-1) > 0
    gids, pids, iou, matched = match_masks(gt, pred, valid)
    good = list(matched.items())
    for key in (sc.layout, 'all'):
        s = stats[key]; s[0] += len(good); s[1] += len(pids); s[2] += len(gids); s[3] += [iou[a, b] for a, b in good]
    if len(good) < max(len(gids), len(pids)):
        print(i, sc.layout, f"gt {len(gids)} pred {len(pids)} matched {len(good)}", [e.reason for e in r.excluded])
for k, (m, p, g, ious) in sorted(stats.items()):
    print(f"{k:8s} P {m/max(p,1):.2f} R {m/max(g,1):.2f} mIoU {np.mean(ious) if ious else 0:.2f}  (pred {p}, gt {g})")
