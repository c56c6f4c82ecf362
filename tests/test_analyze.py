"""`mbbench analyze paper` on the toy task, whose answers are known."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mbbench.analyze import paper
from mbbench.analyze.report import analyze_paper
from mbbench.catalog import canonical_id
from mbbench.errors import MbbenchError
from mbbench.generate.toy import ToyConfig, make_toy_dataset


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


@pytest.mark.slow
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


def test_the_tsne_panels_take_a_rerun_measurements_labels_not_the_replaced_ones(tmp_path, toy):
    """A rerun whose labels changed overwrites the labels sidecar of the earlier row with the
    same identity; that row is superseded, so its labels are not read (nor refused)."""
    from mbbench.analyze.report import _stored_labels
    from mbbench.evaluation.clustering import run_clustering
    from mbbench.evaluation.labels import LabelStore, compact, labels_sha256
    from mbbench.evaluation.results import ResultStore

    store = tmp_path / "rows.jsonl"
    run_clustering(["kmeans-taat"], ["toy"], [0], results=store, progress=False)
    (first,) = ResultStore(store).read()
    rerun = np.arange(toy.n_episodes) % first.k_true  # another partition than k-means'
    again = dataclasses.replace(first, labels_sha256=labels_sha256(rerun))
    ResultStore(store).append(again)
    LabelStore(store).save(again, rerun)
    found = _stored_labels(toy, [store])
    np.testing.assert_array_equal(found["kmeans-taat"], compact(rerun))


@pytest.mark.slow
def test_update_redoes_one_task_and_keeps_the_others(tmp_path):
    import pandas as pd

    from mbbench.cli import main

    out = tmp_path / "analyses"
    small = ["--out", str(out), "--actions-per-behaviour", "200", "--pair-actions", "100",
             "--runs", "3", "--z", "500"]
    assert main(["analyze", "paper", "--dataset", "toy", "--update", *small]) == 2  # nothing yet
    assert main(["analyze", "paper", "--dataset", "toy", *small]) == 0
    first = pd.read_csv(out / "mcs.csv")
    assert main(["analyze", "paper", "--dataset", "toy-noisy", "--update", *small]) == 0
    both = pd.read_csv(out / "mcs.csv")
    assert set(both["task"]) == {"toy", "toy-noisy"}
    pd.testing.assert_frame_equal(both[both["task"] == "toy"].reset_index(drop=True), first)
    readme = (out / "README.md").read_text()
    assert "| toy | " in readme and "| toy-noisy | " in readme
    ids = ",".join(canonical_id(name) for name in ("toy", "toy-noisy"))
    assert f"`mbbench analyze paper --dataset {ids}`" in readme  # the command that remakes both
    # redoing a task replaces its rows instead of adding a second copy
    assert main(["analyze", "paper", "--dataset", "toy", "--update", *small]) == 0
    assert len(pd.read_csv(out / "mcs.csv")) == len(both)
    # tables from before the dataset column cannot be extended
    (out / "wlln.csv").write_text(pd.read_csv(out / "wlln.csv").drop(columns="dataset")
                                  .to_csv(index=False))
    with pytest.raises(MbbenchError, match="no task and dataset columns"):
        analyze_paper(["toy"], out, update=True)


@pytest.fixture
def tiny_training(monkeypatch):
    """A 20-step budget, and the sizes of the training sets of the policies actually trained
    from the moment ``start()`` is called (workers=1 trains in this process)."""
    from mbbench.evaluation import budgets, downstream

    monkeypatch.setitem(budgets.BUDGETS, "tiny", {"steps": 20, "eval_every": 10,
                                                     "eval_episodes": 2, "curve_episodes": 2})
    calls: list[int] = []
    train = downstream.train_and_evaluate

    def counting(task, data, rows, spec, seed, report=None, resume_path=None):
        calls.append(rows.size)
        return train(task, data, rows, spec, seed, resume_path=resume_path)

    def start() -> list[int]:
        monkeypatch.setattr(downstream, "train_and_evaluate", counting)
        return calls

    return start


@pytest.mark.slow
def test_uni_vs_multi_trains_each_behaviour_and_their_union_once(tmp_path, tiny_training):
    from mbbench.analyze import uni_vs_multi as module

    calls = tiny_training()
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


@pytest.mark.slow
def test_uni_vs_multi_reuses_a_downstream_stores_behaviour_policies(tmp_path, tiny_training):
    from mbbench.analyze import uni_vs_multi as module
    from mbbench.evaluation import downstream

    store = tmp_path / "downstream.jsonl"
    downstream.run_downstream(["oracle"], ["toy-tiered"], ["bc"], budget="tiny", results=store,
                              progress=False, report=lambda line: None)
    trained = tiny_training()
    module.uni_vs_multi(["toy-tiered"], ["bc"], tmp_path / "out", budget="tiny",
                        report=lambda line: None, policies=store)
    assert len(trained) == 3  # the tiers' unions only: the oracle trained every behaviour


def test_sweep_points_are_datasets_derived_from_the_episodes(toy):
    from mbbench import catalog
    from mbbench.generate.derive import parse_point

    rare = catalog.load_dataset("toy@imbalance=10")
    counts = np.bincount(rare.labels)
    assert counts[:4].tolist() == [40] * 4 and counts[4:].tolist() == [4, 4]
    assert rare.metadata["id"] == "mbbench/toy/default-mixed-v0@imbalance=10"
    assert parse_point(rare.metadata["id"])[1:] == ("imbalance", 10.0)
    windows = catalog.load_dataset("toy@length=25")
    assert (windows.episode_lengths == 25).all() and windows.n_behaviours == 6
    assert windows.truncations[windows.episode_starts[1:] - 1].all()
    np.testing.assert_array_equal(catalog.load_dataset("toy@noise=0").actions, toy.actions)
    assert catalog.load_dataset("toy@noise=0.3").sha256() == \
        catalog.load_dataset("toy@noise=0.3").sha256()  # deterministic
    assert catalog.load_dataset("toy@behaviours=3").n_behaviours == 3
    assert (np.bincount(catalog.load_dataset("toy@size=5").labels) == 5).all()
    with pytest.raises(Exception, match="unknown sweep 'colour'"):
        catalog.load_dataset("toy@colour=3")


def test_a_sweep_writes_one_row_per_point_and_resumes(tmp_path, monkeypatch):
    from mbbench.analyze.robustness import robustness
    from mbbench.evaluation.clustering import dataset_sha256 as sha_of
    from mbbench.evaluation.results import ResultStore

    results = tmp_path / "rows.jsonl"
    table = robustness("toy", ["kmeans-taat"], [0], ["imbalance", "size"], results, tmp_path,
                       progress=False)
    rows = ResultStore(results).read()
    # imbalance=1 and size=0, 100, 50 are all of the toy's 40 episodes per behaviour: one row
    assert len(rows) == 6 + 6 - 3 and {r.dataset.split("@")[1] for r in rows} >= {
        "imbalance=50", "size=5"}
    assert len(table) == 12 and (table["seeds"] == 1).all()
    from mbbench.analyze import robustness as module
    from mbbench.evaluation import clustering

    hashed = []
    for where in (module, clustering):
        monkeypatch.setattr(where, "dataset_sha256", lambda d: hashed.append(d) or sha_of(d))
    again = robustness("toy", ["kmeans-taat"], [0], ["imbalance", "size"], results, tmp_path,
                       progress=False)
    assert len(ResultStore(results).read()) == 9  # every point served from the store
    assert again["ari_mean"].tolist() == table["ari_mean"].tolist()
    assert hashed == ["mbbench/toy/default-mixed-v0"]  # its base only: the points are kept
    assert (tmp_path / "robustness-mbbench_toy_default-mixed-v0-imbalance.png").exists()


def test_whole_dataset_points_sit_right_of_the_others_not_at_zero():
    import pandas as pd

    from mbbench.analyze.robustness import sweep_positions

    length = pd.Series([0.0, 200, 100, 50, 25])  # 0: whole episodes, the longest of all
    assert sweep_positions("length", length).tolist() == [400, 200, 100, 50, 25]
    assert sweep_positions("imbalance", pd.Series([1.0, 50])).tolist() == [1, 50]


@pytest.mark.slow  # a worker process per point, one of them eating 2.5 GB
def test_a_point_over_the_memory_limit_is_a_failed_row_and_the_sweep_goes_on(tmp_path):
    from mbbench.analyze.robustness import robustness
    from mbbench.evaluation.results import ResultStore
    from tests.test_killed_workers import EatsMemory

    results = tmp_path / "rows.jsonl"
    table = robustness("toy", [EatsMemory, "kmeans-taat"], [0], ["behaviours"], results,
                       tmp_path, progress=False, max_memory_gb=1.0)
    rows = ResultStore(results).read()
    hogs = [r for r in rows if r.method == "eats-memory"]
    assert hogs and all(not r.ok and "passed --max-memory 1 GB" in r.error for r in hogs)
    assert set(table["method"]) == {"kmeans-taat"}  # the failed points are in no curve


def test_scaling_exponent_is_fitted_on_cpu_time_not_wall_time():
    import pandas as pd

    from mbbench.analyze.robustness import scaling_exponents

    n = np.array([1e4, 3e4, 1e5, 3e5])
    table = pd.DataFrame({"sweep": "transitions", "method": "m", "transitions": n,
                          "cpu_s": 1e-4 * n, "time_s": [600.0, 3.0, 10.0, 30.0]})  # a pause
    assert scaling_exponents(table)["m"] == pytest.approx(1.0)


@pytest.mark.slow
def test_the_rebuild_check_sets_the_board_beside_a_rebuild_and_records_the_outcome(tmp_path):
    from mbbench import storage
    from mbbench.analyze.rebuild_check import rebuild_check
    from mbbench.board.page import _other_builds_of
    from mbbench.evaluation.clustering import run_clustering
    from mbbench.generate import manifest

    published = make_toy_dataset(ToyConfig(seed=0)).with_metadata(task="toy")
    rebuilt = make_toy_dataset(ToyConfig(seed=1)).with_metadata(task="toy")
    where = {"task": "toy", "preset": "standard", "variant": "mixed"}
    storage.save_dataset(published, "mbbench/toy/standard-mixed-v0")
    storage.save_dataset(rebuilt, "mbbench/toy/standard-mixed-v1")
    zoo = tmp_path / "datasets.json"
    manifest.update_manifest({
        "mbbench/toy/standard-mixed-v0": {"sha256": published.sha256(), **where},
        "mbbench/toy/standard-mixed-v1": {"sha256": rebuilt.sha256(), **where,
                                          "rebuild_of": "mbbench/toy/standard-mixed-v0"}}, zoo)
    board = tmp_path / "board.jsonl"
    methods = ["kmeans-taat", "kmeans-actions"]
    run_clustering(methods, ["mbbench/toy/standard-mixed-v0"], [0, 1], results=board,
                   progress=False)
    table = rebuild_check(["mbbench/toy/standard-mixed-v1"], [board], tmp_path / "r.jsonl",
                          tmp_path, seeds=2, manifest_path=zoo, methods=methods)
    assert sorted(table["method"]) == sorted(methods) and (table["seeds_rebuild"] == 2).all()
    entries = manifest.read_manifest(zoo)
    check = entries["mbbench/toy/standard-mixed-v1"]["board_check"]
    assert check["cells"] == 2 and check["max_abs_delta"] >= check["mean_abs_delta"] >= 0
    assert "board check: mean" in _other_builds_of(entries, "mbbench/toy/standard-mixed-v0")
    page = (tmp_path / "rebuild-check-toy.md").read_text()
    assert "| kmeans-taat | mixed |" in page and "Same top three" in page
    with pytest.raises(MbbenchError, match="not a published rebuild"):
        rebuild_check(["mbbench/toy/standard-mixed-v0"], [board], tmp_path / "r.jsonl",
                      tmp_path, manifest_path=zoo, methods=methods)
