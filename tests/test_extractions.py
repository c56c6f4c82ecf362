"""``mbbench run --reuse-extractions``: a staged method continues from its first stage's stored
row, with the labels a whole run gives, and runs whole wherever that row does not fit. That
behaviour-aware-refined continued from behaviour-aware's labels gives its own is tested in
tests/test_refined.py."""

from __future__ import annotations

import numpy as np
import pytest

from mbbench.evaluation.clustering import run_clustering
from mbbench.evaluation.labels import LabelStore
from mbbench.evaluation.results import ResultStore
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.registry import isolated_registry, register_method


class FirstStage(ClusteringMethod):
    """Episodes dealt round-robin into ``k`` clusters, rotated by the seed."""

    name = "test-first-stage"

    def __init__(self, k: int = 3):
        self.k = k

    def fit_predict(self, data, n_clusters=None, seed=0):
        return (np.arange(data.n_episodes) + seed) % self.k


class TwoStage(ClusteringMethod):
    """FirstStage, then every cluster id shifted by ``shift``; counts its whole runs."""

    name = "test-two-stage"
    extraction_method = FirstStage.name
    whole_runs = 0

    def __init__(self, k: int = 3, shift: int = 1):
        self.k, self.shift = k, shift

    def fit_predict(self, data, n_clusters=None, seed=0):
        type(self).whole_runs += 1
        return self.continue_from_extraction(data, FirstStage(self.k).fit_predict(data, seed=seed),
                                             seed)

    def extraction_params(self):
        return {"k": self.k}

    def continue_from_extraction(self, data, extracted, seed=0):
        return extracted + self.shift


@pytest.fixture
def staged(monkeypatch):
    with isolated_registry():
        register_method(FirstStage)
        register_method(TwoStage)
        monkeypatch.setattr(TwoStage, "whole_runs", 0)
        yield


def run(method, results, params=None, reuse=True):
    (row,) = run_clustering([method], ["toy"], [1], params={method: params or {}},
                            results=results, progress=False, reuse_extractions=reuse)
    return row


def test_a_staged_method_continues_from_the_stored_first_stage(staged, tmp_path):
    results = tmp_path / "r.jsonl"
    first = run(FirstStage.name, results)
    continued = run(TwoStage.name, results)
    assert TwoStage.whole_runs == 0
    assert continued.runtime["extraction_from"] == first.identity_hash()
    assert continued.time_s >= first.time_s
    whole = run(TwoStage.name, tmp_path / "whole.jsonl")
    assert TwoStage.whole_runs == 1 and "extraction_from" not in whole.runtime
    assert continued.labels_sha256 == whole.labels_sha256
    assert continued.identity() == whole.identity()  # the same measurement


def test_the_whole_method_runs_where_no_stored_first_stage_fits(staged, tmp_path):
    results = tmp_path / "r.jsonl"
    run(FirstStage.name, results, {"k": 2})
    assert "extraction_from" not in run(TwoStage.name, results, {"k": 3}).runtime
    assert "extraction_from" not in run(TwoStage.name, results, {"k": 2}, reuse=False).runtime
    assert TwoStage.whole_runs == 2


def test_a_corrupt_stored_first_stage_is_named_and_the_whole_method_runs(staged, tmp_path):
    results = tmp_path / "r.jsonl"
    first = run(FirstStage.name, results)
    LabelStore(results).path(first).write_bytes(b"not an npz")
    with pytest.warns(UserWarning, match="unreadable labels file"):
        row = run(TwoStage.name, results)
    assert row.ok and TwoStage.whole_runs == 1 and "extraction_from" not in row.runtime



@pytest.mark.slow  # trains four tiny policies
def test_a_downstream_run_clusters_a_staged_method_from_its_stored_first_stage(staged, tmp_path):
    from mbbench.evaluation.downstream import run_downstream

    results = tmp_path / "r.jsonl"
    (first,) = run_clustering([FirstStage.name], ["toy-tiered"], [0], results=results,
                              progress=False)
    (row,) = run_downstream([TwoStage.name], ["toy-tiered"], ["bc"], [0], steps=40,
                            eval_every=20, eval_episodes=2, results=results, progress=False,
                            report=lambda line: None)
    assert row.ok and TwoStage.whole_runs == 0
    (clustering,) = [r for r in ResultStore(results).read() if r.method == TwoStage.name
                     and r.kind == "clustering"]
    assert clustering.runtime["extraction_from"] == first.identity_hash()
