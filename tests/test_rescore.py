"""Stored labels and `mbbench rescore`: rows reproduce from what the methods returned."""

import dataclasses
import json

import numpy as np
import pytest

from mbbench.board.page import render_markdown
from mbbench.cli import main
from mbbench.errors import MbbenchError
from mbbench.evaluation.clustering import run_clustering
from mbbench.evaluation.labels import LabelStore, labels_sha256
from mbbench.evaluation.rescore import rescore
from mbbench.evaluation.results import ResultStore
from mbbench.evaluation.rows import planned_row
from mbbench.methods.behaviour_aware.method import BehaviourAware


@pytest.fixture
def results(tmp_path):
    path = tmp_path / "r.jsonl"
    run_clustering(["kmeans-taat", "kmeans-actions"], ["toy", "toy-noisy"], [0],
                  results=path, progress=False)
    return path


def test_every_row_keeps_its_labels_and_rescores_identically(results):
    rows = ResultStore(results).read()
    store = LabelStore(results)
    assert len(rows) == 4 and all(store.has(r) for r in rows)
    by_level = {r.method: r.label_level for r in rows}
    assert by_level == {"kmeans-taat": "episode", "kmeans-actions": "transition"}
    labels = store.load(rows[0])
    assert labels.dtype == np.int64 and labels_sha256(labels) == rows[0].labels_sha256
    assert {r.outcome for r in rescore([results])} == {"same"}


def test_rescore_reports_and_repairs_a_changed_score(results, capsys):
    lines = results.read_text().splitlines()
    row = json.loads(lines[0])
    row["ari"] = 0.123
    results.write_text("\n".join([json.dumps(row)] + lines[1:]) + "\n")
    (differs,) = [r for r in rescore([results]) if r.outcome == "differs"]
    assert "ari 0.123 ->" in differs.detail
    assert main(["rescore", "--results", str(results)]) == 2
    assert "1 row(s) differ" in capsys.readouterr().err
    assert main(["rescore", "--results", str(results), "--write"]) == 0
    assert {r.outcome for r in rescore([results])} == {"same"}


def test_a_row_a_rerun_replaced_is_superseded_not_an_error(results):
    """A rerun of the same measurement with other labels overwrites the labels sidecar; the
    earlier row is kept in the file, reported as superseded, and the rerun rescores."""
    first = ResultStore(results).read()[0]
    rerun = np.arange(len(LabelStore(results).load(first))) % 2
    again = dataclasses.replace(first, labels_sha256=labels_sha256(rerun))
    ResultStore(results).append(again)
    LabelStore(results).save(again, rerun)
    outcomes = [r.outcome for r in rescore([results]) if r.row.identity() == first.identity()]
    assert outcomes == ["superseded", "differs"]  # the rerun's labels give other scores
    assert main(["rescore", "--results", str(results), "--write"]) == 0
    assert len(ResultStore(results).read()) == 5  # the superseded row is kept
    assert {r.outcome for r in rescore([results])} == {"same", "superseded"}


def test_replaced_or_missing_labels_are_named(results):
    rows = ResultStore(results).read()
    store = LabelStore(results)
    path = store.path(rows[0])
    with open(path, "wb") as handle:
        np.savez_compressed(handle, labels=np.zeros(5, dtype=np.int8))
    path_b = store.path(rows[1])
    path_b.unlink()
    outcomes = {r.row.identity(): r for r in rescore([results])}
    assert "labels differ from the row's labels_sha256" in outcomes[rows[0].identity()].detail
    assert outcomes[rows[1].identity()].outcome == "no-labels"
    path.write_bytes(b"not a zip")
    with pytest.raises(MbbenchError, match="unreadable labels file"):
        store.load(rows[0])


def test_failed_rows_have_no_labels_and_rescore_skips_them(tmp_path):
    from mbbench.methods import ClusteringMethod

    class Raises(ClusteringMethod):
        name = "rescore-raises"

        def fit_predict(self, data, n_clusters=None, seed=0):
            raise RuntimeError("boom")

    path = tmp_path / "r.jsonl"
    (row,) = run_clustering([Raises], ["toy"], results=path, progress=False)
    assert row.labels_sha256 is None and not LabelStore(path).has(row)
    assert [r.outcome for r in rescore([path])] == ["failed-row"]


def test_runtime_settings_stay_out_of_the_identity_and_the_columns(tmp_path):
    plain = planned_row(BehaviourAware(), "toy", "sha", 0)
    traced = planned_row(BehaviourAware(diagnostics=str(tmp_path), device="cpu"), "toy", "sha",
                         0)
    assert plain.identity() == traced.identity()
    assert "diagnostics" not in plain.params and "device" not in plain.params
    other = planned_row(BehaviourAware(g=7), "toy", "sha", 0)
    assert other.identity() != plain.identity()
    for row in (plain, traced):
        row.status, row.ari, row.ari_episode, row.nmi = "ok", 1.0, 1.0, 1.0
        row.k_estimated = row.k_true = 6
    text = render_markdown([plain], figure=None)
    assert "| dataset | behaviour-aware |" in text and "diagnostics" not in text
