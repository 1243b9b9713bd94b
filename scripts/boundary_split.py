"""Dev probe (issue 11, session 26): split merged objects at learned boundaries, perception only.

Stages (each writes one file; run them in order; the collections are a perception pass a scene):

    .venv/bin/python scripts/boundary_split.py edges DATA START STOP OUT.npz
    .venv/bin/python scripts/boundary_split.py fit-edges EDGES.npz OUT.npz [MORE.npz ...]
    .venv/bin/python scripts/boundary_split.py pairs EDGE_W.npz DATA START STOP OUT.npy
    .venv/bin/python scripts/boundary_split.py fit-pairs PAIRS.npy OUT.npz [MORE.npy ...]
    .venv/bin/python scripts/boundary_split.py misses EDGE_W.npz [PAIR_W.npz|-] DATA N OUT.json
    .venv/bin/python scripts/segmentation_misses.py --summary OUT.json

1. `edges`: every grid edge the segmentation keeps (not cut), with 23 local and wider-baseline
   features (`edge_features`) and its label: 1 when its two points belong to two true
   objects, 0 when to the same one (all boundary edges, a sample of the others).
2. `fit-edges`: a ReLU MLP (32, 16) of the probability that an edge is an object boundary.
3. The split (`split_at_boundaries`), after segment.merge_tiny_components: in each component,
   seeds are the connected points all of whose edges score under SEED_P (groups of at least
   MIN_SEED points); a flood in ascending edge probability (Kruskal) grows them without ever
   joining two seeds; regions whose shared border scores under MERGE_P on average join, and
   regions that are not object-sized join the neighbour they share most border with.
   `pairs` records every pair of split regions (the crease judge's 25 pair features plus the
   border's mean and median probability and its log length) with its label.
4. `fit-pairs`: an MLP (8) of "one object" over those pairs, and `misses` runs
   scripts/segmentation_misses.py with the split and that judge (`-`: no judge).
   BOUNDARY_MAX_REGIONS=2 in the environment leaves whole a component the split would cut
   into more than two regions (the multi-way splits are where it went wrong).
Session 26's edge judge, its 350 labelled split pairs (scenes 0-999 of build/cj21/train) and
their pair judge are in runs/boundary_split_probe/ (`misses runs/boundary_split_probe/
edge_judge.npz runs/boundary_split_probe/pair_judge.npz build/s18dev 100 OUT.json`).
Nothing here is used by a build; the figures are in docs/results.md, "Session 26".
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import real2sim.perception.segment as seg  # noqa: E402
from real2sim.perception.crease_judge import CreaseJudge  # noqa: E402
from real2sim.perception.creases import graph_components  # noqa: E402
from real2sim.perception.part_pairs import PartView, pair_features  # noqa: E402

SEED_P, MERGE_P, MIN_SEED, JOIN_P = 0.2, 0.85, 100, 0.5
# a component that splits into more regions than this stays whole (0: no limit)
MAX_REGIONS = int(os.environ.get("BOUNDARY_MAX_REGIONS", "0"))
OFFSETS = (2, 4)  # pixels beyond each end of an edge for the wider-baseline features


def edge_features(pts, cols, normals, pixels, shape, edges, cd, camera):
    """(E, 23) features of grid edges (E, 2) between points (N, 3), table frame."""
    h, w = shape
    index = np.full(h * w, -1, np.int64)
    index[pixels] = np.arange(len(pts))
    r, c = pixels // w, pixels % w
    i, j = edges[:, 0], edges[:, 1]
    sr, sc = np.sign(r[j] - r[i]), np.sign(c[j] - c[i])
    hue = seg.chroma(cols)

    def pair(a, b):
        d = pts[a] - pts[b]
        length = np.linalg.norm(d, axis=1)
        concave = np.einsum("ij,ij->i", normals[a] - normals[b], d) / np.maximum(length, 1e-6)
        return [length / cd, np.linalg.norm(cols[a] - cols[b], axis=1),
                np.linalg.norm(hue[a] - hue[b], axis=1),
                np.einsum("ij,ij->i", normals[a], normals[b]), concave]

    feats = pair(i, j)
    outer = {}
    for k in OFFSETS:
        a = index[np.clip(r[i] - k * sr, 0, h - 1) * w + np.clip(c[i] - k * sc, 0, w - 1)]
        b = index[np.clip(r[j] + k * sr, 0, h - 1) * w + np.clip(c[j] + k * sc, 0, w - 1)]
        valid = (a >= 0) & (b >= 0)
        a, b = np.where(a >= 0, a, i), np.where(b >= 0, b, j)
        outer[k] = (a, b)
        wide = pair(a, b)
        feats += [wide[0] / (k + 1)] + wide[1:] + [valid.astype(float)]
    a, b = outer[OFFSETS[0]]
    ta, tb = np.linalg.norm(cols[a] - cols[i], axis=1), np.linalg.norm(cols[b] - cols[j], axis=1)
    z = pts[:, 2]
    feats += [np.maximum(ta, tb), np.minimum(ta, tb), np.minimum(z[i], z[j]),
              np.maximum(z[i], z[j]), np.linalg.norm(pts[i] - camera, axis=1),
              0.5 * (cols[i].mean(1) + cols[j].mean(1))]
    return np.stack(feats, 1)


def mlp_probability(weights, x):
    """(N,) probabilities of the MLP whose arrays (mean, std, w0, b0, ...) are `weights`:
    the judges' own forward pass (perception/crease_judge.CreaseJudge)."""
    n = sum(1 for k in weights if k.startswith("w"))
    layers = [(weights[f"w{k}"], weights[f"b{k}"]) for k in range(n)]
    return CreaseJudge(weights["mean"], weights["std"], layers, 0.5).probabilities(x)


def fit_mlp(x, y, hidden, steps, lr=3e-3, weight_decay=1e-5, batch=None, seed=0,
            positive_power=1.0, adamw=True):
    """A ReLU MLP of P(y = 1); the positives weigh ((1 - share) / share) ** positive_power
    against the negatives (1: balanced classes); full batch, or `batch` drawn a step."""
    import torch
    torch.manual_seed(seed)
    mean, std = x.mean(0), np.maximum(x.std(0), 1e-3)
    xt = torch.tensor((x - mean) / std, dtype=torch.float32)
    yt = torch.tensor(y, dtype=torch.float32)
    widths = (x.shape[1],) + tuple(hidden) + (1,)
    layers = []
    for k in range(len(widths) - 1):
        layers.append(torch.nn.Linear(widths[k], widths[k + 1]))
        if k < len(widths) - 2:
            layers.append(torch.nn.ReLU())
    net = torch.nn.Sequential(*layers)
    optimiser = torch.optim.AdamW if adamw else torch.optim.Adam
    opt = optimiser(net.parameters(), lr=lr, weight_decay=weight_decay)
    share = float(yt.mean())
    ratio = ((1 - share) / share) ** positive_power
    weight = torch.where(yt > 0.5, ratio, 1.0)
    weight = weight / weight.mean()
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        pick = torch.as_tensor(rng.choice(len(y), batch)) if batch else slice(None)
        loss = torch.nn.functional.binary_cross_entropy_with_logits(
            net(xt[pick])[:, 0], yt[pick], weight[pick])
        opt.zero_grad()
        loss.backward()
        opt.step()
    out = {"mean": mean, "std": std}
    for k, m in enumerate(m for m in net if isinstance(m, torch.nn.Linear)):
        out[f"w{k}"] = m.weight.detach().numpy().T.astype(np.float64)
        out[f"b{k}"] = m.bias.detach().numpy().astype(np.float64)
    return out


def report_edges(weights, x, y):
    """AUC and the shares flagged at a few thresholds, on held-back edges."""
    p = mlp_probability(weights, x)
    order = np.argsort(-p)
    tp, fp = np.cumsum(y[order]), np.cumsum(1 - y[order])
    print("AUC", round(float(np.trapezoid(tp / tp[-1], fp / fp[-1])), 4))
    for t in (0.5, 0.8, 0.9, 0.95):
        print(f"p >= {t}: boundary edges {np.mean(p[y == 1] >= t):.3f}, "
              f"others {np.mean(p[y == 0] >= t):.4f}")


def report_pairs(x, y, scene, folds=5):
    """Cross-validated accuracy of the pair judge (folds by scene number)."""
    guess = np.zeros(len(y))
    for f in range(folds):
        test = scene % folds == f
        weights = fit_mlp(x[~test], y[~test], (8,), 2000, weight_decay=1e-2)
        guess[test] = mlp_probability(weights, x[test])
    print(f"{folds}-fold accuracy at 0.5: {np.mean((guess >= 0.5) == (y > 0.5)):.3f}")


def _find(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


def split_component(n, e, p, sized):
    """(n,) region of each point of one component (-1: unreached), e (M, 2) its kept
    edges in local indices, p (M,) their boundary probabilities; sized(local idx) -> bool."""
    strong = np.zeros(n)
    np.maximum.at(strong, e[:, 0], p)
    np.maximum.at(strong, e[:, 1], p)
    seed_point = strong < SEED_P
    weak = e[seed_point[e[:, 0]] & seed_point[e[:, 1]]]
    lab = np.where(seed_point, graph_components(weak, n), -1)
    ids, counts = np.unique(lab[lab >= 0], return_counts=True)
    big = ids[counts >= MIN_SEED]
    if len(big) < 2:
        return np.zeros(n, np.int64)
    seed_of = np.full(n, -1)
    for k, i in enumerate(big):
        seed_of[lab == i] = k
    parent = np.arange(n)
    for q in np.argsort(p, kind="stable"):
        a, b = _find(parent, e[q, 0]), _find(parent, e[q, 1])
        if a == b or (seed_of[a] >= 0 and seed_of[b] >= 0):
            continue  # the same set, or two seeds' territories
        parent[b] = a
        if seed_of[a] < 0:
            seed_of[a] = seed_of[b]
    region = seed_of[[_find(parent, i) for i in range(n)]]
    ra, rb = region[e[:, 0]], region[e[:, 1]]
    cross = (ra != rb) & (ra >= 0) & (rb >= 0)
    k = len(big)
    total, count = np.zeros((k, k)), np.zeros((k, k))
    np.add.at(total, (ra[cross], rb[cross]), p[cross])
    np.add.at(count, (ra[cross], rb[cross]), 1)
    total, count = total + total.T, count + count.T
    weak_pairs = np.argwhere((count > 0) & (total < MERGE_P * np.maximum(count, 1)))
    merged = graph_components(weak_pairs, k)
    out = np.where(region >= 0, merged[np.maximum(region, 0)], -1)
    while out.max() > 0:
        small = [r for r in np.unique(out[out >= 0]) if not sized(np.flatnonzero(out == r))]
        if not small:
            break
        r = small[0]
        ra, rb = out[e[:, 0]], out[e[:, 1]]
        nb = np.concatenate([rb[(ra == r) & (rb != r) & (rb >= 0)],
                             ra[(rb == r) & (ra != r) & (ra >= 0)]])
        out[out == r] = np.bincount(nb).argmax() if len(nb) else -1
        ids = np.unique(out[out >= 0])
        remap = np.full(out.max() + 2, -1)
        remap[ids] = np.arange(len(ids))
        out = np.where(out >= 0, remap[np.maximum(out, 0)], -1)
    return out


STATE = {"edge_w": None, "pair_w": None, "record": None, "mask": None, "scene": -1}
_component_labels, _classify_edges = seg.component_labels, seg.classify_edges
_merge_tiny = seg.merge_tiny_components


def _component_labels_hook(pts, cols, pixels, camera_table, shape, cfg, *a, **k):
    STATE.update(pixels=pixels, shape=shape, camera=np.asarray(camera_table))
    return _component_labels(pts, cols, pixels, camera_table, shape, cfg, *a, **k)


def _classify_edges_hook(points, colors, normals, edges, cfg):
    keep, colour_only = _classify_edges(points, colors, normals, edges, cfg)
    STATE.update(keep=keep, normals=normals)
    return keep, colour_only


def split_at_boundaries(labels, pts, cols, edges, colour_only, cfg):
    """merge_tiny_components, then the split and the pair judge (module docstring)."""
    labels = _merge_tiny(labels, pts, cols, edges, colour_only, cfg).copy()
    kept = edges[STATE["keep"]]
    p = mlp_probability(STATE["edge_w"], edge_features(
        pts, cols, STATE["normals"], STATE["pixels"], STATE["shape"], kept,
        cfg.cluster_distance_m, STATE["camera"]))
    same = labels[kept[:, 0]] == labels[kept[:, 1]]
    nxt = labels.max() + 1
    for comp in np.unique(labels):
        idx = np.flatnonzero(labels == comp)
        inside = same & (labels[kept[:, 0]] == comp)
        if len(idx) < 2 * MIN_SEED or not (p[inside] >= SEED_P).any():
            continue
        local = np.full(len(pts), -1)
        local[idx] = np.arange(len(idx))
        region = split_component(len(idx), local[kept[inside]], p[inside],
                                 lambda members: seg.is_object_sized(pts[idx[members]], cfg))
        if MAX_REGIONS and region.max() + 1 > MAX_REGIONS:
            continue
        for r in range(1, region.max() + 1):
            labels[idx[region == r]] = nxt
            nxt += 1
    border = same & (labels[kept[:, 0]] != labels[kept[:, 1]])
    if not border.any():
        return labels
    ends = np.sort(np.stack([labels[kept[border, 0]], labels[kept[border, 1]]], 1), 1)
    pairs, which = np.unique(ends, axis=0, return_inverse=True)
    which = which.reshape(-1)
    pb = p[border]
    border_stats = np.array([[pb[which == q].mean(), np.median(pb[which == q]),
                              np.log((which == q).sum())] for q in range(len(pairs))])
    view = PartView(labels, pts, cols, STATE["normals"], kept, STATE["pixels"])
    feats = np.concatenate([pair_features(view, pairs), border_stats], 1)
    if STATE["record"] is not None:
        truth = STATE["mask"][STATE["pixels"]]
        for f, (a, b) in zip(feats, pairs):
            ca, cb = np.bincount(truth[labels == a]), np.bincount(truth[labels == b])
            if min(ca.max() / ca.sum(), cb.max() / cb.sum()) >= 0.6:
                STATE["record"].append(np.r_[STATE["scene"], ca.argmax() == cb.argmax(), f])
    if STATE["pair_w"] is not None:
        join = mlp_probability(STATE["pair_w"], feats) >= JOIN_P
        labels = graph_components(pairs[join], int(labels.max()) + 1)[labels]
    return labels


def _install(edge_w, pair_w=None):
    STATE["edge_w"], STATE["pair_w"] = edge_w, pair_w
    seg.component_labels = _component_labels_hook
    seg.classify_edges = _classify_edges_hook
    seg.merge_tiny_components = split_at_boundaries


def _scenes(data, start, stop):
    from real2sim.perception.geometric import perceive_geometric
    from real2sim.synth.dataset import load_dataset
    from real2sim.types import RGBDFrame
    from real2sim.config import PerceptionConfig
    dataset, cfg = load_dataset(data), PerceptionConfig()
    for i in range(start, stop):
        view = dataset.load_scene(i).views[0]
        STATE.update(mask=view.masks.reshape(-1), scene=i)
        frame = RGBDFrame(color=view.color, depth_m=view.depth_m, intrinsics=view.intrinsics)
        try:
            yield i, view, perceive_geometric(frame, cfg, complete=False)
        except Exception as exc:  # a view without a table: no samples
            print(i, "skipped:", exc, flush=True)


def collect_edges(data, start, stop, out, interior_per_boundary=4, seed=0):
    rng = np.random.default_rng(seed)
    rows = []

    def record(pts, cols, pixels, camera_table, shape, cfg, *a, **k):
        labels, normals, edges, keep = _component_labels(pts, cols, pixels, camera_table,
                                                         shape, cfg, *a, **k)
        kept = edges[keep]
        truth = STATE["mask"][pixels]
        ga, gb = truth[kept[:, 0]], truth[kept[:, 1]]
        both = (ga > 0) & (gb > 0)
        boundary, inner = np.flatnonzero(both & (ga != gb)), np.flatnonzero(both & (ga == gb))
        m = min(len(inner), max(interior_per_boundary * len(boundary), 2000))
        inner = rng.choice(inner, m, replace=False) if m < len(inner) else inner
        pick = np.concatenate([boundary, inner])
        rows.append((edge_features(pts, cols, normals, pixels, shape, kept[pick],
                                   cfg.cluster_distance_m, np.asarray(camera_table)),
                     np.r_[np.ones(len(boundary)), np.zeros(len(inner))],
                     np.full(len(pick), STATE["scene"])))
        return labels, normals, edges, keep

    seg.component_labels = record
    for i, _, _ in _scenes(data, start, stop):
        print(i, sum(len(r[1]) for r in rows), flush=True)
    np.savez(out, X=np.concatenate([r[0] for r in rows]), Y=np.concatenate([r[1] for r in rows]),
             S=np.concatenate([r[2] for r in rows]))


def main(argv):
    stage = argv[0]
    if stage == "edges":
        collect_edges(argv[1], int(argv[2]), int(argv[3]), argv[4])
    elif stage == "fit-edges":  # every tenth scene held back for the report
        parts = [np.load(p) for p in [argv[1]] + argv[3:]]
        x = np.concatenate([p["X"] for p in parts]).astype(np.float64)
        y = np.concatenate([p["Y"] for p in parts])
        held = np.concatenate([p["S"] for p in parts]) % 10 == 9
        weights = fit_mlp(x[~held], y[~held], (32, 16), 3000, batch=4096,
                          positive_power=0.5, adamw=False)
        report_edges(weights, x[held], y[held])
        np.savez(argv[2], **weights)
    elif stage == "pairs":
        _install(dict(np.load(argv[1])))
        STATE["record"] = []
        for i, _, _ in _scenes(argv[2], int(argv[3]), int(argv[4])):
            print(i, len(STATE["record"]), flush=True)
        np.save(argv[5], np.array(STATE["record"]))
    elif stage == "fit-pairs":
        rows = np.concatenate([np.load(p) for p in [argv[1]] + argv[3:]])
        report_pairs(rows[:, 2:], rows[:, 1], rows[:, 0])
        np.savez(argv[2], **fit_mlp(rows[:, 2:], rows[:, 1], (8,), 2000, weight_decay=1e-2))
    elif stage == "misses":
        _install(dict(np.load(argv[1])), None if argv[2] == "-" else dict(np.load(argv[2])))
        import segmentation_misses
        sys.argv = ["segmentation_misses.py"] + argv[3:]
        segmentation_misses.main()
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main(sys.argv[1:])
