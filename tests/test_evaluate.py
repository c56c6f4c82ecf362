import json
import sys
import time

import numpy as np
import pytest

from mbbench.evaluation.clustering import run_clustering
from mbbench.evaluation.evaluate import evaluate
from mbbench.evaluation.limits import PeakMemory
from mbbench.evaluation.rows import ResultRow
from mbbench.methods import ClusteringMethod


class Raises(ClusteringMethod):
    name = "broken-raises"

    def fit_predict(self, data, n_clusters=None, seed=0):
        raise RuntimeError("boom")


class WrongLength(ClusteringMethod):
    name = "broken-length"

    def fit_predict(self, data, n_clusters=None, seed=0):
        return np.zeros(data.n_episodes + 1, dtype=int)


class ReturnsNaN(ClusteringMethod):
    name = "broken-nan"

    def fit_predict(self, data, n_clusters=None, seed=0):
        out = np.zeros(data.n_episodes)
        out[3] = np.nan
        return out


class Sleeps(ClusteringMethod):
    name = "broken-sleeps"

    def fit_predict(self, data, n_clusters=None, seed=0):
        time.sleep(30)
        return np.zeros(data.n_episodes, dtype=int)


class Mutates(ClusteringMethod):
    name = "broken-mutates"

    def fit_predict(self, data, n_clusters=None, seed=0):
        data.actions[:] = 0
        return np.zeros(data.n_episodes, dtype=int)


def test_broken_plugins_give_failed_rows_and_others_still_run(tmp_path):
    results = tmp_path / "results.jsonl"
    start = time.perf_counter()
    rows = run_clustering([Raises, WrongLength, ReturnsNaN, Sleeps, "kmeans-taat"], ["toy"],
                         results=results, time_limit=1.0, progress=False)
    assert time.perf_counter() - start < 20
    by_method = {r.method: r for r in rows}
    assert by_method["broken-raises"].error.startswith("raised RuntimeError: boom")
    assert "returned 241 labels; expected 240" in by_method["broken-length"].error
    assert "NaN" in by_method["broken-nan"].error
    assert "time limit of 1 s" in by_method["broken-sleeps"].error
    assert by_method["kmeans-taat"].status == "ok"
    stored = [json.loads(line) for line in results.read_text().splitlines()]
    assert sorted(r["status"] for r in stored) == ["failed"] * 4 + ["ok"]


@pytest.mark.slow
def test_broken_plugins_in_worker_processes(tmp_path):
    rows = run_clustering([Raises, Sleeps, "kmeans-taat"], ["toy"], results=None, workers=2,
                         time_limit=1.0, progress=False)
    statuses = {r.method: r.status for r in rows}
    assert statuses == {"broken-raises": "failed", "broken-sleeps": "failed",
                        "kmeans-taat": "ok"}


def test_method_cannot_modify_the_dataset(toy):
    before = toy.actions.copy()
    row = evaluate(Mutates, toy)
    assert row.status == "failed" and "read-only" in row.error
    np.testing.assert_array_equal(toy.actions, before)
    assert toy.actions.flags.writeable


def test_row_records_provenance_and_scores(toy):
    row = evaluate("kmeans-taat", toy, seed=2)
    for key in ("dataset_sha256", "ari", "ari_episode", "nmi", "k_estimated", "k_true",
                "time_s", "peak_memory_mb", "labels_sha256", "timestamp"):
        assert getattr(row, key) is not None, key
    assert row.dataset_sha256 == toy.sha256()
    assert row.params["n_init"] == 10
    assert row.track == "given-k"
    assert row.versions["numpy"] == np.__version__
    assert ResultRow.from_dict(json.loads(json.dumps(row.to_dict()))) == row


def test_unlabelled_dataset_fails_cleanly(toy):
    unlabelled = toy.with_labels(np.full(toy.n_episodes, -1))
    row = evaluate("kmeans-taat", unlabelled)
    assert row.status == "failed" and "ground-truth labels" in row.error


def test_float_integral_labels_are_accepted(toy):
    class FloatLabels(ClusteringMethod):
        name = "float-labels"

        def fit_predict(self, data, n_clusters=None, seed=0):
            return data.labels.astype(float)

    row = evaluate(FloatLabels, toy)
    assert row.status == "ok" and row.ari == 1.0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self")
def test_peak_memory_counts_heap_an_earlier_run_freed():
    """A long-lived worker's next run reuses the heap an earlier run freed; unless that heap
    goes back to the OS first, the run's resident size never rises and it reads as 0 MiB."""
    def allocate():  # 64 MiB in 8 KiB arrays: glibc serves these from its heap, not mmap
        return len([np.ones(1024) for _ in range(8192)])

    allocate()  # the earlier run: its 64 MiB are freed but stay in the process's heap
    with PeakMemory() as memory:
        allocate()
    assert memory.mb is not None and 48 <= memory.mb <= 128


class NapsThenAnswers(ClusteringMethod):
    name = "naps-then-answers"

    def fit_predict(self, data, n_clusters=None, seed=0):
        time.sleep(0.5)  # wall time passes, as on a machine busy with other jobs
        return np.zeros(data.n_episodes, dtype=int)


def test_row_keeps_cpu_time_apart_from_wall_time(toy):
    row = evaluate(NapsThenAnswers, toy)
    assert row.ok and row.time_s >= 0.5 and row.cpu_s is not None and row.cpu_s < 0.25


class CountsThreads(ClusteringMethod):
    """Records how many threads its BLAS/OpenMP pools and torch would use."""

    name = "counts-threads"
    seen: dict = {}

    def fit_predict(self, data, n_clusters=None, seed=0):
        import torch
        from threadpoolctl import threadpool_info
        CountsThreads.seen = {"torch": torch.get_num_threads(),
                              "pools": {pool["num_threads"] for pool in threadpool_info()}}
        return np.zeros(data.n_episodes, dtype=int)


def test_a_method_runs_on_one_thread_and_the_caller_keeps_its_own(toy):
    """A lone worker gets a thread per core; on a busy machine those threads wait for each
    other, and the row's time measures the load rather than the method."""
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert evaluate(CountsThreads, toy).ok
        assert CountsThreads.seen == {"torch": 1, "pools": {1}}
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
