"""Training of the crease judge (perception/crease_judge.py) on synth data sets.

Two stages, both resumable in out_dir:
  * collection: each scene's views are segmented with the crease rule alone while every
    pair the rule joins is recorded with its features (perception/part_pairs.py) and its
    label, 1 when both parts belong mostly to the same true object (the masks), 0 when not;
    pairs of which a part is less than MIN_PURITY one object are ambiguous and left out.
    Written to out_dir/pairs.npz every `save_every` scenes, so a stopped run goes on from
    the last scene saved (the slow part: a perception pass per view).
  * fitting: a ReLU MLP on the standardised features, AdamW on the class-balanced binary
    cross-entropy (wrong joins are the rarer class), full batch, a few seconds on a CPU.
    Every (1 / val_fraction)-th scene is never trained on; the threshold is the one of the
    least validation cost, wrong joins weighing wrong_join_cost against refused right ones
    (1: the best accuracy; ties: the higher, which undoes fewer splits). The result is
    out_dir/crease_judge.npz, with log.jsonl of the fit.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from real2sim.config import PerceptionConfig, load_config
from real2sim.errors import ConfigError, DataError, PerceptionError
from real2sim.perception.crease_judge import CreaseJudge
from real2sim.perception.part_pairs import FEATURE_NAMES, PartView, pair_features
from real2sim.train.checks import check_bounds, check_fraction_below_one

MIN_PURITY = 0.6  # share of a part's points of its main true object (or the background)
PAIRS_NAME = "pairs.npz"
JUDGE_NAMES = {"crease": "crease_judge.npz", "colour": "colour_judge.npz",
               "depth": "depth_judge.npz"}
THRESHOLDS = tuple(round(0.05 * i, 2) for i in range(2, 19))  # 0.1 .. 0.9
# (field, smallest allowed value, bound allowed), as train/checks.COMMON_BOUNDS: a judge
# config has no checkpoints or time budget, and scenes = 0 means all of them
_JUDGE_BOUNDS = (("scenes", 0, True), ("views", 1, True), ("save_every", 1, True),
                 ("val_fraction", 0.0, True), ("wrong_join_cost", 0.0, False),
                 ("steps", 1, True), ("lr", 0.0, False),
                 ("weight_decay", 0.0, True), ("threads", 0, True), ("log_every", 1, True),
                 ("batch_size", 1, True))


@dataclass(frozen=True)
class CreaseJoinTrainConfig:
    task: str = "crease_join"  # marks the TOML for `real2sim train`
    # "crease": the crease judge (pairs the crease rule joins); "colour": the colour judge
    # (pairs of components that border along colour-only cuts, perception/colour_joins.py);
    # "depth": the depth judge (pairs that border along depth steps, perception/depth_joins.py)
    joins: str = "crease"
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    seed: int = 0
    scenes: int = 0  # the first this many scenes of each data set; 0 = all
    # further synth data sets collected after the one `real2sim train` names, in this order
    # (their scenes numbered on after it); repo-relative or absolute
    more_data: tuple[str, ...] = ()
    views: int = 1  # views per scene (view_00 first)
    save_every: int = 25  # scenes between saves of pairs.npz
    val_fraction: float = 0.2  # share of the scenes (spread) only for the threshold
    hidden: tuple[int, ...] = (16,)  # MLP hidden widths
    steps: int = 3000  # full-batch AdamW steps
    lr: float = 3e-3
    weight_decay: float = 1e-2
    # what a wrong join costs against a right one refused when the threshold is chosen on
    # the validation pairs (1: the best accuracy); a depth join of two objects merges them,
    # a refused one leaves a piece that was apart before anyway
    wrong_join_cost: float = 1.0
    threads: int = 1
    device: str = "cpu"  # the fit is tiny; kept for `real2sim train`'s device check
    log_every: int = 500
    batch_size: int = 1  # unused: `real2sim train` checks it divides over the processes


class PairRecorder:
    """A judge that records the pairs with their labels and answers `allow` for every one
    (a crease judge allows every join: the rule alone; a colour judge none: today's
    segmentation)."""

    def __init__(self, masks: np.ndarray, allow: bool = True):
        self.masks = masks.reshape(-1)
        self.allow = allow
        self.features: list[np.ndarray] = []
        self.labels: list[np.ndarray] = []

    def __call__(self, view: PartView, pairs: np.ndarray) -> np.ndarray:
        truth = self.masks[view.pixels]
        owner, purity = {}, {}
        for part in np.unique(pairs):
            counts = np.bincount(truth[view.parts == part])
            owner[part], purity[part] = counts.argmax(), counts.max() / counts.sum()
        clear = np.array([min(purity[p], purity[q]) >= MIN_PURITY for p, q in pairs], bool)
        if clear.any():
            self.features.append(pair_features(view, pairs[clear]))
            self.labels.append(np.array([owner[p] == owner[q] for p, q in pairs[clear]],
                                        np.float32))
        return np.full(len(pairs), self.allow, bool)


def _read_pairs(path: Path) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    if not path.is_file():
        return 0, np.zeros((0, len(FEATURE_NAMES)), np.float32), np.zeros(0, np.float32), \
            np.zeros(0, np.int64)
    with np.load(path, allow_pickle=False) as data:
        if str(data["features_names"]) != ",".join(FEATURE_NAMES):
            raise DataError(f"{path}: recorded with other pair features; delete it to collect "
                            "again")
        return int(data["scenes_done"]), data["features"], data["labels"], data["scene"]


def _write_pairs(path: Path, done: int, features, labels, scene) -> None:
    tmp = path.with_name(f".{path.stem}.tmp.npz")
    np.savez(tmp, scenes_done=np.int64(done), features=features, labels=labels, scene=scene,
             features_names=np.array(",".join(FEATURE_NAMES)))
    tmp.replace(path)


def _scene_list(data_dir: str | Path, cfg: CreaseJoinTrainConfig) -> list[tuple[object, int]]:
    """(data set, scene index) of every scene to collect, in collection order."""
    from real2sim.synth.dataset import load_dataset
    out = []
    for path in (data_dir, *cfg.more_data):
        dataset = load_dataset(path)
        n = len(dataset) if cfg.scenes <= 0 else min(cfg.scenes, len(dataset))
        out += [(dataset, k) for k in range(n)]
    return out


def collect_pairs(data_dir: str | Path, cfg: CreaseJoinTrainConfig, out_dir: Path,
                  progress: Callable[[dict], None] | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(features (P, F), labels (P,), scene number (P,)) of the data sets, from out_dir's
    pairs.npz as far as it goes, the rest collected and saved."""
    from real2sim.perception.geometric import perceive_geometric
    from real2sim.types import RGBDFrame
    scenes = _scene_list(data_dir, cfg)
    path = out_dir / PAIRS_NAME
    done, features, labels, scene = _read_pairs(path)
    feats, labs, scns = [features], [labels], [scene]
    for number in range(done, len(scenes)):
        dataset, index = scenes[number]
        synth = dataset.load_scene(index)
        for view in synth.views[:cfg.views]:
            recorder = PairRecorder(view.masks, allow=cfg.joins == "crease")
            judges = {f"{cfg.joins}_judge": recorder}
            frame = RGBDFrame(color=view.color, depth_m=view.depth_m, intrinsics=view.intrinsics)
            try:
                perceive_geometric(frame, cfg.perception, complete=False, **judges)
            except PerceptionError as exc:  # a view with no table gives no pairs, no stop
                if progress:
                    progress({"cache_scene": number, "of": len(scenes), "skipped": str(exc)})
                continue
            feats += recorder.features
            labs += recorder.labels
            scns += [np.full(len(x), number, np.int64) for x in recorder.labels]
        if progress:
            progress({"cache_scene": number + 1, "of": len(scenes)})
        if (number + 1) % cfg.save_every == 0 or number + 1 == len(scenes):
            _write_pairs(path, number + 1, np.concatenate(feats), np.concatenate(labs),
                         np.concatenate(scns))
    return np.concatenate(feats), np.concatenate(labs), np.concatenate(scns)


def fit_judge(features: np.ndarray, labels: np.ndarray, scene: np.ndarray,
              cfg: CreaseJoinTrainConfig, log: Callable[[dict], None] | None = None
              ) -> tuple[CreaseJudge, dict]:
    """The MLP fitted on the training scenes' pairs, its threshold chosen on the validation
    scenes'; returns (judge, validation figures)."""
    import torch
    torch.manual_seed(cfg.seed)
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    # every (1 / val_fraction)-th scene number, so each data set and layout is in it
    val = np.floor((scene + 1) * cfg.val_fraction) > np.floor(scene * cfg.val_fraction)
    train = ~val
    if train.sum() < 10 or len(np.unique(labels[train])) < 2:
        raise DataError(f"crease judge: {int(train.sum())} training pairs of "
                        f"{len(np.unique(labels[train]))} classes; use more scenes (need both "
                        "right and wrong joins)")
    mean = features[train].mean(axis=0)
    std = np.maximum(features[train].std(axis=0), 1e-3)
    x = torch.as_tensor((features - mean) / std, dtype=torch.float32)
    y = torch.as_tensor(labels, dtype=torch.float32)
    widths = (len(FEATURE_NAMES),) + tuple(cfg.hidden) + (1,)
    layers: list[torch.nn.Module] = []
    for k in range(len(widths) - 1):
        layers.append(torch.nn.Linear(widths[k], widths[k + 1]))
        if k < len(widths) - 2:
            layers.append(torch.nn.ReLU())
    net = torch.nn.Sequential(*layers)
    positive = float(y[train].mean())
    weight = torch.where(y > 0.5, 0.5 / positive, 0.5 / (1.0 - positive))
    optimizer = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    xt, yt, wt = x[train], y[train], weight[train]
    start = time.perf_counter()
    for step in range(1, cfg.steps + 1):
        loss = torch.nn.functional.binary_cross_entropy_with_logits(net(xt)[:, 0], yt, wt)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        if log and (step % cfg.log_every == 0 or step == 1):
            log({"step": step, "loss": float(loss.detach()),
                 "elapsed_s": round(time.perf_counter() - start, 2)})
    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    judge = CreaseJudge(mean, std, [(m.weight.detach().numpy().T.copy(),
                                     m.bias.detach().numpy().copy()) for m in linears],
                        threshold=0.5, step=cfg.steps)
    pick = val if val.any() else train
    prob = judge.probabilities(features[pick])
    truth = labels[pick] > 0.5
    # the least costly threshold, the higher on a tie (it undoes fewer splits)
    costs = [(cfg.wrong_join_cost * float(np.sum((prob >= t) & ~truth))
              + float(np.sum((prob < t) & truth)), -t) for t in THRESHOLDS]
    judge.threshold = -min(costs)[1]
    accuracy = float(np.mean((prob >= judge.threshold) == truth))
    vetoed = prob < judge.threshold
    figures = {"val_pairs": int(pick.sum()), "val_wrong_joins": int((~truth).sum()),
               "val_accuracy": accuracy, "val_accuracy_rule": float(truth.mean()),
               "val_vetoed_wrong": int((vetoed & ~truth).sum()),
               "val_vetoed_right": int((vetoed & truth).sum()), "threshold": judge.threshold,
               "train_pairs": int(train.sum())}
    return judge, figures


def train_crease_join(data_dir: str | Path, cfg: CreaseJoinTrainConfig, out_dir: str | Path,
                      resume: bool = True, progress: Callable[[dict], None] | None = None
                      ) -> Path:
    """Collect (or resume collecting) the pairs, fit the judge; returns crease_judge.npz."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if not resume:
        (out_dir / PAIRS_NAME).unlink(missing_ok=True)
    start = time.perf_counter()
    features, labels, scene = collect_pairs(data_dir, cfg, out_dir, progress)
    log_path = out_dir / "log.jsonl"

    def log(record: dict) -> None:
        if progress:
            progress(record)
        with log_path.open("a") as f:
            f.write(json.dumps(record) + "\n")

    judge, figures = fit_judge(features, labels, scene, cfg, log)
    log({**figures, "step": cfg.steps, "elapsed_s": round(time.perf_counter() - start, 1)})
    return judge.save(out_dir / JUDGE_NAMES[cfg.joins])


def load_crease_join_config(path: str | Path) -> CreaseJoinTrainConfig:
    """The TOML's config, checked before the pairs are collected (the slow part: a value
    out of range would otherwise fail only at the fit, or never)."""
    cfg = load_config(path, base=CreaseJoinTrainConfig())
    if cfg.joins not in JUDGE_NAMES:
        raise ConfigError(f"{path}: joins = {cfg.joins!r}; valid: {', '.join(JUDGE_NAMES)}")
    check_bounds(cfg, path, _JUDGE_BOUNDS)
    check_fraction_below_one(cfg, path, "val_fraction",
                             "that share of the scenes only picks the threshold, the rest trains")
    if not all(isinstance(w, int) and not isinstance(w, bool) and w >= 1 for w in cfg.hidden):
        raise ConfigError(f"{path}: hidden = {list(cfg.hidden)}; must be layer widths >= 1 "
                          f"([] for logistic regression; default "
                          f"{list(CreaseJoinTrainConfig().hidden)})")
    return cfg
