"""`mbbench analyze paper` on the toy task, whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from mbbench.analyze import paper
from mbbench.generate.toy import ToyConfig, make_toy_dataset


@pytest.fixture(scope="module")
def toy():
    return make_toy_dataset(ToyConfig())


def test_taat_separates_the_behaviours_better_than_single_actions(toy):
    scores = paper.separation(toy, per_behaviour=500).set_index("feature")
    assert scores.loc["TAAT", "silhouette"] > scores.loc["action", "silhouette"] + 0.3
    assert scores.loc["TAAT", "calinski_harabasz"] > scores.loc["action", "calinski_harabasz"]
    assert scores.loc["TAAT", "davies_bouldin"] < scores.loc["action", "davies_bouldin"]


def test_observation_1_same_behaviour_actions_are_closer_at_small_percentiles():
    """With little per-step noise each behaviour's actions form their own dense region."""
    quiet = make_toy_dataset(ToyConfig(sigma=0.05, quality_spread=0.0))
    curve, matrix = paper.observation_1(quiet, per_behaviour=300, percentiles=(5, 50, 100))
    ratio = curve.set_index("percentile")["ratio"]
    assert ratio[5] < 1.0 and ratio[5] < ratio[100]
    values = matrix.to_numpy()
    assert values.shape == (6, 6) and np.allclose(values, values.T)
    assert (np.diag(values) <= values.min(axis=1) + 1e-9).all()  # own behaviour nearest


def test_the_wlln_distance_falls_with_the_window_length(toy):
    frame = paper.wlln(toy, windows=(1, 2, 5, 10, 20, 50))
    distance = frame["mean_distance"].to_numpy()
    assert list(frame["window"]) == [1, 2, 5, 10, 20, 50]
    assert (np.diff(distance) < 0).all() and distance[-1] < distance[0] / 3


def test_mcs_finds_one_behaviour_at_small_g(toy):
    frame = paper.mcs_success(toy, g_values=(2, 3, 4), runs=10, z=2000)
    assert (frame["success_rate"] >= 0.9).all()
    assert list(frame["g"]) == [2, 3, 4] and (frame["runs"] == 10).all()


def test_the_command_writes_every_table_and_figure(tmp_path):
    from mbbench.cli import main

    out = tmp_path / "analyses"
    assert main(["analyze", "paper", "--dataset", "toy", "--out", str(out),
                 "--actions-per-behaviour", "200", "--pair-actions", "100", "--runs", "3",
                 "--z", "500"]) == 0
    for name in ("separation.csv", "observation1.csv", "wlln.csv", "mcs.csv", "README.md",
                 "observation1.png", "wlln.png", "mcs.png", "observation1-toy.png",
                 "tsne-toy.png"):
        assert (out / name).stat().st_size > 0, name
    assert "| toy | " in (out / "README.md").read_text()


def test_uni_vs_multi_trains_each_behaviour_and_their_union_once(tmp_path, monkeypatch):
    from mbbench.analyze import uni_vs_multi as module
    from mbbench.benchmark import downstream

    calls = []
    train = downstream.train_and_evaluate

    def counting(task, data, rows, spec, seed, report=None):
        calls.append(rows.size)
        return train(task, data, rows, spec, seed)

    monkeypatch.setattr(downstream, "train_and_evaluate", counting)
    monkeypatch.setitem(downstream.BUDGETS, "tiny", {"steps": 20, "eval_every": 10,
                                                     "eval_episodes": 2, "curve_episodes": 2})
    frame = module.uni_vs_multi(["toy-tiered"], ["bc"], tmp_path, budget="tiny",
                                report=lambda line: None)
    assert len(calls) == 9  # 3 tiers x (2 behaviours + their union)
    assert sorted(set(frame["tier"])) == ["expert", "intermediate", "weak"]
    assert len(frame) == 9 * 2 and set(frame["step"]) == {10, 20}
    multi = frame[frame["set"] == "multi"]
    assert (multi["behaviour"] == "multi").all() and len(multi) == 3 * 2
    module.uni_vs_multi(["toy-tiered"], ["bc"], tmp_path, budget="tiny",
                        report=lambda line: None)
    assert len(calls) == 9  # the rerun trained nothing
    assert (tmp_path / "uni-vs-multi-toy.png").stat().st_size > 1000
