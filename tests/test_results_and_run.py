import json
import subprocess
import sys

import pytest

from mbbench import storage
from mbbench.cli import main
from mbbench.errors import MbbenchError
from mbbench.evaluation.clustering import run_clustering
from mbbench.evaluation.results import ResultStore, latest_rows
from mbbench.evaluation.rows import ResultRow
from mbbench.methods import get_method


@pytest.mark.slow
def test_cli_run_on_fresh_install_builds_toy_on_the_fly(tmp_path, datasets_root):
    results = tmp_path / "r.jsonl"
    proc = subprocess.run(
        [sys.executable, "-m", "mbbench.cli", "run", "--method", "kmeans-taat", "--dataset",
         "toy", "--results", str(results), "--quiet"],
        capture_output=True, text=True,
    )
    assert proc.returncode == 0, proc.stderr
    (row,) = [json.loads(line) for line in results.read_text().splitlines()]
    assert row["ari"] >= 0.95 and row["k_estimated"] == 6 and row["k_true"] == 6
    assert "kmeans-taat" in proc.stdout and "toy" in proc.stdout
    assert not datasets_root.exists() or not any(datasets_root.rglob("data"))


def test_rerun_skips_done_rows_unless_forced(tmp_path):
    results = tmp_path / "r.jsonl"
    run_clustering(["kmeans-taat"], ["toy"], [0, 1], results=results, progress=False)
    rows = run_clustering(["kmeans-taat"], ["toy"], [0, 1, 2], results=results, progress=False)
    assert sorted(bool(r.cached) for r in rows) == [False, True, True]
    assert len(ResultStore(results).read()) == 3
    run_clustering(["kmeans-taat"], ["toy"], [0], results=results, force=True, progress=False)
    assert len(ResultStore(results).read()) == 4



def test_rows_of_an_older_revision_are_rerun_and_replaced(tmp_path, monkeypatch):
    """A method whose ``revision`` went up (a rule rewritten, no hyperparameter added) is rerun
    where the store holds its older rows; the new row replaces the old, then is served."""
    results = tmp_path / "r.jsonl"
    (first,) = run_clustering(["kmeans-taat"], ["toy"], [0], results=results, progress=False)
    assert first.method_revision == 0
    monkeypatch.setattr(get_method("kmeans-taat"), "revision", 1)
    (rerun,) = run_clustering(["kmeans-taat"], ["toy"], [0], results=results, progress=False)
    assert not rerun.cached and rerun.method_revision == 1
    (latest,) = latest_rows(ResultStore(results).read())
    assert latest.method_revision == 1 and latest.identity() == first.identity()
    (served,) = run_clustering(["kmeans-taat"], ["toy"], [0], results=results, progress=False)
    assert served.cached

def test_params_change_the_key(tmp_path):
    results = tmp_path / "r.jsonl"
    run_clustering(["kmeans-taat"], ["toy"], results=results, progress=False)
    rows = run_clustering(["kmeans-taat"], ["toy"], params={"kmeans-taat": {"n_init": 2}},
                         results=results, progress=False)
    assert not rows[0].cached and rows[0].params["n_init"] == 2


def test_store_tolerates_interrupted_last_line_and_rejects_corruption(tmp_path):
    path = tmp_path / "r.jsonl"
    store = ResultStore(path)
    store.append(ResultRow(method="a", dataset="toy", seed=0, status="ok"))
    with open(path, "a") as handle:
        handle.write('{"method": "b", "se')
    with pytest.warns(UserWarning, match="incomplete last line"):
        assert [r.method for r in store.read()] == ["a"]
    store.append(ResultRow(method="c", dataset="toy", seed=0, status="ok"))
    path.write_text(path.read_text().replace('{"method": "b", "se\n', ""))
    assert [r.method for r in store.read()] == ["a", "c"]
    good = path.read_text().splitlines()[0]
    path.write_text(good + '\nnot json\n' + good + '\n')
    with pytest.raises(MbbenchError, match="line 2 is not valid JSON"):
        store.read()
    path.write_text(good.replace('"schema": 2', '"schema": 1') + "\n")
    with pytest.raises(MbbenchError, match="line 1: row schema 1, expected 2"):
        store.read()
    path.write_text(good.replace('"seed": 0', '"sead": 0') + "\n")
    with pytest.raises(MbbenchError, match="unknown field.*sead"):
        store.read()


def test_cli_errors_are_one_line(capsys):
    assert main(["run", "--method", "nope", "--dataset", "toy"]) == 2
    assert "unknown method 'nope'" in capsys.readouterr().err
    assert main(["run", "--method", "kmeans-taat", "--dataset", "toy",
                 "--param", "bogus=1"]) == 2
    assert "no method being run has a hyperparameter 'bogus'" in capsys.readouterr().err
    assert main(["run", "--method", "kmeans-taat", "--dataset", "toy",
                 "--param", "n_init=many"]) == 2
    assert "expected a int" in capsys.readouterr().err
    assert main(["run", "--method", "kmeans-taat", "--dataset", "all"]) == 2
    assert "'all' found no local datasets" in capsys.readouterr().err


def test_cli_param_scoping(tmp_path, capsys):
    results = tmp_path / "r.jsonl"
    assert main(["run", "--method", "kmeans-taat,gmm-bic-taat", "--dataset", "toy", "--quiet",
                 "--param", "kmeans-taat:n_init=3", "--param", "feature=mean",
                 "--results", str(results)]) == 0
    rows = {r.method: r for r in ResultStore(results).read()}
    assert rows["kmeans-taat"].params["n_init"] == 3
    assert rows["gmm-bic-taat"].params["n_init"] == 3 - 0  # its own default is 3 as well
    assert rows["gmm-bic-taat"].params["feature"] == "mean"


def test_cli_methods_lists_tracks_and_params(capsys):
    assert main(["methods"]) == 0
    out = capsys.readouterr().out
    assert "kmeans-taat  [given-k]  from mbbench" in out
    assert "dbscan-taat  [estimates-k]" in out
    assert "selection='silhouette'" in out


def test_ray_backend_without_ray_is_a_clear_error(monkeypatch):
    import builtins

    from mbbench.parallel import run_parallel

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(MbbenchError, match=r"needs Ray: pip install 'mbbench\[ray\]'"):
        list(run_parallel(str, [1], backend="ray", progress=False))
    with pytest.raises(MbbenchError, match="unknown backend"):
        list(run_parallel(str, [1], backend="dask", progress=False))
    with pytest.raises(MbbenchError, match="--workers must be >= 1"):
        list(run_parallel(str, [1], workers=0, progress=False))


@pytest.mark.slow
def test_demo_on_real_data_regenerates_hopper_from_the_zoo(tmp_path, capsys, datasets_root):
    from pathlib import Path

    from mbbench.methods import available_methods

    zoo = Path(__file__).resolve().parents[1] / "zoo"
    out = tmp_path / "demo"
    assert main(["demo", "--episodes", "5", "--zoo", str(zoo), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "## ARI: mixed" in printed and "## ARI: imbalanced" in printed
    assert "Beside the paper (Table 1, Hopper" in printed and "KM+TAAT" in printed
    rows = ResultStore(out / "results.jsonl").read()
    assert len(rows) == 2 * len(available_methods()) and all(r.ok for r in rows)
    assert {r.dataset for r in rows} == {"mbbench/hopper/demo-mixed-v0",
                                         "mbbench/hopper/demo-imbalanced-v0"}
    mixed = storage.load_dataset("mbbench/hopper/demo-mixed-v0")
    assert mixed.n_episodes == 30 and sorted(set(mixed.labels)) == list(range(6))
    assert main(["demo", "--episodes", "5", "--zoo", str(zoo), "--out", str(out)]) == 0
    assert len(ResultStore(out / "results.jsonl").read()) == len(rows)  # rerun: all cached


@pytest.mark.slow
def test_toy_demo_runs_the_chosen_methods_and_prints_the_board(tmp_path, capsys):
    """The toy demo, on two fast methods: every method runs in the real-data demo above."""
    chosen = ["kmeans-taat", "pg-kmeans"]
    out = tmp_path / "demo"
    assert main(["demo", "--toy", "--seeds", "1", "--method", ",".join(chosen),
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for variant in ("mixed", "imbalanced", "noisy"):
        assert f"## ARI: {variant}" in printed
    header = next(line for line in printed.splitlines() if line.startswith("| dataset"))
    assert all(name in header for name in chosen) and "behaviour-aware" not in header
    assert (out / "README.md").exists() and (out / "ari.png").exists()
    assert len(ResultStore(out / "results.jsonl").read()) == 3 * len(chosen)
