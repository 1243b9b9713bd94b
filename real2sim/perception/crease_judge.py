"""The learned criterion for undoing a crease split: a small MLP over perception/part_pairs.py's
pair features says whether two touching parts the crease rule would join are one object.

It can only keep a split the rule would undo, never join what the rule keeps apart (a box on
a box). Trained by `real2sim train` with a `task = "crease_join"` config on synthetic scenes,
whose masks say which parts are one object (real2sim/train/crease_join.py); the decision
threshold is chosen on a validation split and stored with the weights. Runs in NumPy: the
build does not import torch for it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from real2sim.errors import ModelError
from real2sim.perception.part_pairs import (FEATURE_NAMES, PartView, hollow_pairs,
                                            pair_features, part_stats)

JUDGE_FORMAT = 1
_LOADED: dict[tuple[str, int], "CreaseJudge"] = {}


class CreaseJudge:
    """Standardised features -> ReLU MLP -> probability that a pair is one object."""

    def __init__(self, mean: np.ndarray, std: np.ndarray, layers: list[tuple[np.ndarray,
                 np.ndarray]], threshold: float, step: int = 0):
        self.mean, self.std = np.asarray(mean, np.float64), np.asarray(std, np.float64)
        self.layers = [(np.asarray(w, np.float64), np.asarray(b, np.float64))
                       for w, b in layers]
        self.threshold, self.step = float(threshold), int(step)

    def probabilities(self, features: np.ndarray) -> np.ndarray:
        """(P,) probability of "one object" for features (P, F)."""
        x = (np.asarray(features, np.float64) - self.mean) / self.std
        for k, (w, b) in enumerate(self.layers):
            x = x @ w + b
            if k < len(self.layers) - 1:
                x = np.maximum(x, 0.0)
        return 1.0 / (1.0 + np.exp(-x[:, 0]))

    def __call__(self, view: PartView, pairs: np.ndarray) -> np.ndarray:
        """(P,) bool: the pairs (P, 2) that may join: those the net finds one object, and
        the inside and outside of a hollow object (part_pairs.hollow_pairs) whatever it
        finds."""
        stats = part_stats(view, pairs)
        join = self.probabilities(pair_features(view, pairs, stats)) >= self.threshold
        if not join.all():
            join[~join] = hollow_pairs(view, pairs[~join], stats)
        return join

    def save(self, path: str | Path) -> Path:
        """Write the weights as .npz (arrays only, no pickles), atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {"mean": self.mean, "std": self.std, "threshold": np.float64(self.threshold),
                  "step": np.int64(self.step), "format": np.int64(JUDGE_FORMAT),
                  "features": np.array(",".join(FEATURE_NAMES))}
        for k, (w, b) in enumerate(self.layers):
            arrays[f"w{k}"], arrays[f"b{k}"] = w.astype(np.float32), b.astype(np.float32)
        tmp = path.with_name(f".{path.stem}.tmp.npz")
        np.savez(tmp, **arrays)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "CreaseJudge":
        path = Path(path)
        if not path.is_file():
            raise ModelError(f"{path}: crease judge weights not found; train them with "
                             "`real2sim train --config configs/crease_join.toml` or set "
                             "perception.crease_join = \"rule\"")
        try:
            with np.load(path, allow_pickle=False) as data:
                fmt, names = int(data["format"]), str(data["features"])
                n_layers = sum(1 for k in data.files if k.startswith("w"))
                layers = [(data[f"w{k}"], data[f"b{k}"]) for k in range(n_layers)]
                judge = cls(data["mean"], data["std"], layers, float(data["threshold"]),
                            int(data["step"]))
        except (OSError, ValueError, KeyError) as exc:
            raise ModelError(f"{path}: cannot read crease judge weights ({type(exc).__name__}: "
                             f"{exc}); retrain them with `real2sim train`") from None
        if fmt != JUDGE_FORMAT or names != ",".join(FEATURE_NAMES):
            raise ModelError(f"{path}: crease judge weights are for other features (format "
                             f"{fmt}); retrain them with `real2sim train`")
        return judge


def load_crease_judge(path: str) -> CreaseJudge:
    """The judge of a config path (repo-relative or absolute), loaded once per process."""
    from real2sim.config import resolve_checkpoint
    resolved = resolve_checkpoint(path)
    key = (str(resolved), resolved.stat().st_mtime_ns if resolved.is_file() else 0)
    if key not in _LOADED:
        _LOADED[key] = CreaseJudge.load(resolved)
    return _LOADED[key]
