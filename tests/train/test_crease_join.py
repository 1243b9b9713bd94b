"""Training of the crease judge (real2sim/train/crease_join.py)."""
import numpy as np
import pytest

from real2sim.errors import DataError
from real2sim.perception.part_pairs import FEATURE_NAMES
from real2sim.train import crease_join
from real2sim.train.crease_join import CreaseJoinTrainConfig, fit_judge, train_crease_join

RGB = FEATURE_NAMES.index("rgb_distance")


def colour_pairs(n=600, seed=0):
    """Pairs that are one object exactly when their colours are close (a fifth are not)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(0, 1, (n, len(FEATURE_NAMES))).astype(np.float32)
    wrong = rng.uniform(size=n) < 0.2
    x[:, RGB] = np.where(wrong, rng.uniform(0.3, 0.9, n), rng.uniform(0.0, 0.2, n))
    return x, (~wrong).astype(np.float32), np.arange(n) // 6


def test_fit_learns_what_the_rule_gets_wrong():
    x, y, scene = colour_pairs()
    records = []
    judge, figures = fit_judge(x, y, scene, CreaseJoinTrainConfig(steps=300, log_every=50),
                               records.append)
    losses = [r["loss"] for r in records]
    assert losses[-1] < 0.5 * losses[0]
    # the rule joins every pair: right for the 80 % that are one object
    assert figures["val_accuracy_rule"] < 0.9
    assert figures["val_accuracy"] > 0.97
    assert figures["val_vetoed_wrong"] > 0.9 * figures["val_wrong_joins"]
    x_new, y_new, _ = colour_pairs(seed=1)
    agree = (judge.probabilities(x_new) >= judge.threshold) == (y_new > 0.5)
    assert agree.mean() > 0.95


def test_one_class_of_pairs_is_a_clear_error():
    x, y, scene = colour_pairs()
    with pytest.raises(DataError, match="both right and wrong joins"):
        fit_judge(x, np.ones_like(y), scene, CreaseJoinTrainConfig(steps=5))


@pytest.mark.parametrize("joins", ["crease", "colour", "depth"])
def test_collection_resumes_from_its_saved_pairs(tmp_path, tiny_data, monkeypatch, joins):
    cfg = CreaseJoinTrainConfig(steps=50, views=1, joins=joins)
    x, y, scene = colour_pairs(n=60)
    crease_join._write_pairs(tmp_path / crease_join.PAIRS_NAME, 2, x, y, scene)

    def no_perception(*args, **kwargs):
        raise AssertionError("all scenes were collected; nothing to perceive")

    monkeypatch.setattr("real2sim.perception.geometric.perceive_geometric", no_perception)
    path = train_crease_join(tiny_data, cfg, tmp_path)
    assert path.name == f"{joins}_judge.npz" and path.is_file()
    assert (tmp_path / "log.jsonl").read_text().count("val_accuracy_rule") == 1


def test_collection_records_labelled_pairs_of_a_data_set(tmp_path, tiny_data):
    cfg = CreaseJoinTrainConfig(views=2)
    features, labels, scene = crease_join.collect_pairs(tiny_data, cfg, tmp_path)
    assert features.shape[1] == len(FEATURE_NAMES) and len(features) == len(labels)
    assert set(np.unique(labels)) <= {0.0, 1.0} and set(np.unique(scene)) <= {0, 1}
    done, saved, _, _ = crease_join._read_pairs(tmp_path / crease_join.PAIRS_NAME)
    assert done == 2 and np.array_equal(saved, features)


def test_more_data_sets_are_numbered_on(tmp_path, tiny_data):
    cfg = CreaseJoinTrainConfig(views=1, more_data=(str(tiny_data),))
    assert [k for _, k in crease_join._scene_list(tiny_data, cfg)] == [0, 1, 0, 1]
    crease_join.collect_pairs(tiny_data, cfg, tmp_path)
    assert crease_join._read_pairs(tmp_path / crease_join.PAIRS_NAME)[0] == 4


def test_a_colour_recorder_labels_the_pairs_and_joins_none():
    from real2sim.perception.part_pairs import PartView
    parts = np.repeat([0, 1, 2], 40)  # parts 0 and 1 lie on true object 5, part 2 on 6
    masks = np.repeat([5, 5, 6], 40)
    rng = np.random.default_rng(0)
    view = PartView(parts, rng.normal(0, 0.02, (120, 3)), rng.uniform(size=(120, 3)),
                    np.tile([0.0, 0.0, 1.0], (120, 1)), np.zeros((0, 2), np.int64),
                    np.arange(120))
    recorder = crease_join.PairRecorder(masks, allow=False)
    assert not recorder(view, np.array([[0, 1], [1, 2]])).any()
    assert recorder.labels[0].tolist() == [1.0, 0.0] and recorder.features[0].shape[0] == 2


def test_an_unknown_kind_of_join_is_refused(tmp_path):
    from real2sim.errors import ConfigError
    path = tmp_path / "judge.toml"
    path.write_text('task = "crease_join"\njoins = "texture"\n')
    with pytest.raises(ConfigError, match="joins = 'texture'"):
        crease_join.load_crease_join_config(path)


@pytest.mark.parametrize("line, key", [
    ("steps = 0", "steps = 0"), ("lr = -0.001", "lr = -0.001"), ("views = 0", "views = 0"),
    ("save_every = 0", "save_every = 0"), ("val_fraction = 1.0", "val_fraction = 1.0"),
    ("scenes = -1", "scenes = -1"), ("hidden = [16, 0]", "hidden = \\[16, 0\\]")])
def test_a_judge_config_out_of_range_is_refused_when_loaded(tmp_path, line, key):
    from real2sim.errors import ConfigError
    path = tmp_path / "judge.toml"
    path.write_text(f'task = "crease_join"\njoins = "colour"\n{line}\n')
    with pytest.raises(ConfigError, match=key):
        crease_join.load_crease_join_config(path)


def test_the_shipped_judge_configs_load():
    from pathlib import Path
    root = Path(__file__).resolve().parents[2] / "configs"
    for name in ("crease_join.toml", "colour_join.toml", "depth_join.toml"):
        cfg = crease_join.load_crease_join_config(root / name)
        assert cfg.steps >= 1 and 0 <= cfg.val_fraction < 1


def test_no_hidden_layer_is_a_valid_judge_config(tmp_path):
    path = tmp_path / "judge.toml"
    path.write_text('task = "crease_join"\nhidden = []\n')
    assert crease_join.load_crease_join_config(path).hidden == ()


def test_a_costly_wrong_join_raises_the_threshold():
    # overlapping classes, so the threshold trades wrong joins for refused right ones
    x, y, scene = colour_pairs(n=900, seed=3)
    rng = np.random.default_rng(4)
    x[:, RGB] += rng.normal(0, 0.15, len(x))
    plain, a = fit_judge(x, y, scene, CreaseJoinTrainConfig(steps=200))
    careful, b = fit_judge(x, y, scene, CreaseJoinTrainConfig(steps=200, wrong_join_cost=8.0))
    assert careful.threshold > plain.threshold
    assert b["val_wrong_joins"] - b["val_vetoed_wrong"] < a["val_wrong_joins"] - a["val_vetoed_wrong"]
    assert a["val_accuracy"] >= b["val_accuracy"]
