"""`mbbench downstream`: rows with Multi, Uni*, Uni-offline and Oracle Uni*, policies trained
once and reused, resume after an interruption, failed rows, and one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from mbbench.errors import MbbenchError
from mbbench.evaluation import downstream
from mbbench.evaluation.downstream import HEADLINES, run_downstream
from mbbench.evaluation.results import ResultStore
from mbbench.methods import get_method

TINY = {"steps": 40, "eval_every": 20, "eval_episodes": 2}


@pytest.fixture
def counted(monkeypatch):
    """Count the policies actually trained (workers=1 trains in this process)."""
    calls = []
    train = downstream.train_and_evaluate

    def counting(task, data, rows, spec, seed, report=None, resume_path=None):
        calls.append((rows.size, spec.algorithm, seed))
        return train(task, data, rows, spec, seed, resume_path=resume_path)

    monkeypatch.setattr(downstream, "train_and_evaluate", counting)
    return calls


def run(tmp_path, methods=("oracle", "kmeans-taat"), **kwargs):
    settings = {"algorithms": ["bc"], "seeds": [0], "results": tmp_path / "r.jsonl",
                "progress": False, "report": lambda line: None, **TINY, **kwargs}
    return run_downstream(list(methods), ["toy-tiered"], **settings)


@pytest.mark.slow
def test_rows_hold_the_four_headline_numbers_and_every_cluster(tmp_path, counted):
    rows = run(tmp_path)
    assert [r.method for r in rows] == ["oracle", "kmeans-taat"]
    assert all(r.ok and r.kind == "downstream" for r in rows), [r.error for r in rows]
    oracle, kmeans = rows
    for row in rows:
        assert set(HEADLINES) <= set(row.downstream)
        assert [p["step"] for p in row.downstream["multi"]["curve"]] == [20, 40]
        assert row.downstream["uni_star"]["score"] == max(c["score"]
                                                          for c in row.downstream["clusters"])
        assert row.training["algorithm"] == "bc" and row.training["steps"] == 40
        assert row.versions["d3rlpy"] and row.labels_sha256
    assert oracle.downstream["uni_star"] == oracle.downstream["oracle_uni_star"]
    assert oracle.downstream["multi"] == kmeans.downstream["multi"]  # the same policy
    # Multi + 6 behaviours, and only the k-means clusters that are not a behaviour exactly
    distinct = {c["transitions"] for c in kmeans.downstream["clusters"]}
    assert len(counted) <= 7 + len(distinct)
    # the k-means row reused the labels of the clustering row it stored first
    stored = ResultStore(tmp_path / "r.jsonl").read()
    clustering = [r for r in stored if r.kind == "clustering"]
    assert [r.method for r in clustering] == ["kmeans-taat"]
    assert clustering[0].labels_sha256 == kmeans.labels_sha256


@pytest.mark.slow
def test_a_rerun_serves_rows_and_policies_from_the_store(tmp_path, counted):
    first = run(tmp_path)
    trained = len(counted)
    again = run(tmp_path)
    assert len(counted) == trained and all(r.cached for r in again)
    assert [r.downstream for r in again] == [r.downstream for r in first]
    more = run(tmp_path, seeds=[0, 1])  # a new seed trains only its own policies
    assert sum(seed == 1 for _, _, seed in counted) == len(counted) - trained
    assert len(more) == 4



@pytest.mark.slow
def test_rows_on_an_older_revision_of_the_method_are_remade(tmp_path, counted, monkeypatch):
    """When a method's ``revision`` goes up, its clustering runs again and the downstream row
    on its clusters is made again (the oracle's is served); policies of training sets that
    came out the same are reused, not retrained."""
    run(tmp_path)
    trained = len(counted)
    monkeypatch.setattr(get_method("kmeans-taat"), "revision", 1)
    oracle, kmeans = run(tmp_path)
    assert oracle.cached and not kmeans.cached and kmeans.method_revision == 1
    assert len(counted) == trained  # the same labels: the same policies, from the store
    stored = [r for r in ResultStore(tmp_path / "r.jsonl").read() if r.kind == "clustering"]
    assert [r.method_revision for r in stored] == [0, 1]

@pytest.mark.slow
def test_an_interrupted_run_resumes_with_the_missing_policies(tmp_path, counted, monkeypatch):
    train = downstream.train_and_evaluate

    def interrupted_at_the_fourth(task, data, rows, spec, seed, report=None, resume_path=None):
        if len(counted) == 3:
            raise KeyboardInterrupt
        return train(task, data, rows, spec, seed, resume_path=resume_path)

    monkeypatch.setattr(downstream, "train_and_evaluate", interrupted_at_the_fourth)
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, methods=["oracle"])
    assert len(list((tmp_path / "r.jsonl.policies").glob("*.json"))) == 3
    counted.clear()
    monkeypatch.setattr(downstream, "train_and_evaluate", train)
    rows = run(tmp_path, methods=["oracle"])
    assert rows[0].ok
    assert len(list((tmp_path / "r.jsonl.policies").glob("*.json"))) == 7


@pytest.mark.slow
def test_a_diverging_policy_gives_a_failed_row_and_the_rest_goes_on(tmp_path, monkeypatch):
    train = downstream.train_and_evaluate

    def diverging_on_small_sets(task, data, rows, spec, seed, report=None, resume_path=None):
        if spec.algorithm == "td3bc" and rows.size < data.n_transitions:
            raise MbbenchError("TD3+BC diverged: loss nan at gradient step 7")
        return train(task, data, rows, spec, seed, resume_path=resume_path)

    monkeypatch.setattr(downstream, "train_and_evaluate", diverging_on_small_sets)
    rows = run(tmp_path, methods=["oracle"], algorithms=["bc", "td3bc"], steps=10,
               eval_every=0)
    bc, td3bc = rows
    assert bc.ok and not td3bc.ok
    assert "TD3+BC diverged: loss nan at gradient step 7" in td3bc.error
    assert "behaviour" in td3bc.error  # names the training set
    monkeypatch.setattr(downstream, "train_and_evaluate", train)
    fixed = run(tmp_path, methods=["oracle"], algorithms=["bc", "td3bc"], steps=10,
                eval_every=0)
    assert fixed[0].cached and fixed[1].ok and not fixed[1].cached


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"algorithms": ["ppo"]}, "unknown algorithm 'ppo'"),
    ({"methods": ["no-such-method"]}, "no-such-method"),
    ({"budget": "huge"}, "unknown budget 'huge'"),
    ({"steps": 0}, "steps must be >= 1"),
])
def test_bad_input_is_refused_before_any_work(tmp_path, counted, kwargs, message):
    with pytest.raises(MbbenchError, match=message):
        run(tmp_path, **kwargs)
    assert not counted and not (tmp_path / "r.jsonl").exists()


def test_a_dataset_of_another_environment_is_refused():
    from mbbench import catalog

    data = catalog.load_dataset("toy-tiered")
    assert downstream.dataset_task(data).name == "toy"
    with pytest.raises(MbbenchError, match="made in 'AdroitHandDoor-v1'.*regenerate"):
        downstream.dataset_task(data.with_metadata(task="door", env_id="AdroitHandDoor-v1"))
    with pytest.raises(MbbenchError, match="names no task"):
        downstream.dataset_task(data.with_metadata(task=None))


@pytest.mark.slow
def test_the_board_gets_a_downstream_section_in_table_7s_layout(tmp_path):
    from mbbench.board.page import publish
    from mbbench.evaluation.clustering import run_clustering

    run_clustering(["kmeans-taat"], ["toy"], results=tmp_path / "r.jsonl", progress=False)
    rows = run(tmp_path, seeds=[0, 1])
    page = publish([tmp_path / "r.jsonl"], tmp_path / "board").read_text()
    section = page[page.index("## Downstream"):]
    assert "### BC on the clusters of kmeans-taat" in section
    assert "### BC on the clusters of oracle" in section
    assert "| *paper, Table 7 average* | 0.627 | 0.902 |" in section
    multi = np.array([r.downstream["multi"]["score"] for r in rows if r.method == "oracle"])
    assert f"| toy | {multi.mean():.3f} ± {multi.std():.3f} |" in section
    assert "## ARI: mixed" in page  # the clustering rows still make the ARI board
    for figure in ("ari.png", "downstream-curves.png", "downstream-vs-ari.png"):
        assert (tmp_path / "board" / figure).stat().st_size > 1000


@pytest.mark.slow
def test_the_board_keeps_each_budget_in_its_own_table_and_never_averages_across(tmp_path):
    """Rows of 20 and 40 gradient steps: two tables, each named by its budget, with its own
    average; an average over both is refused; every table has final / last-3 / best."""
    from mbbench.board import downstream as board
    from mbbench.evaluation.scores import curve_summary

    short = run(tmp_path, methods=["oracle"], steps=20, eval_every=5)
    long = run(tmp_path, methods=["oracle"], steps=40, eval_every=10)
    section = "\n".join(board.downstream_section(short + long))
    assert "### BC on the clusters of oracle, 20 steps" in section
    assert "### BC on the clusters of oracle, 40 steps" in section
    assert section.count("| **average** |") == 2
    gaps = [r.downstream["uni_star"]["score"] - r.downstream["multi"]["score"]
            for r in short + long]
    assert (f"| BC | oracle | toy | 20: {gaps[0]:+.3f}, Uni* ahead on {int(gaps[0] > 0)}/1; "
            f"40: {gaps[1]:+.3f}, Uni* ahead on {int(gaps[1] > 0)}/1 |") in section
    with pytest.raises(MbbenchError, match="different budgets \\(20, 40 steps\\)"):
        board._mean_cell({"toy": short + long}, ["toy"], "multi")
    (row,) = long
    summary = curve_summary([p["score"] for p in row.downstream["multi"]["curve"]])
    assert len(row.downstream["multi"]["curve"]) == 4  # checkpoints at 10, 20, 30, 40
    cell = " / ".join(f"{summary[k]:.3f}" for k in ("final", "last3", "best"))
    assert f"| toy | {cell} |" in section


@pytest.mark.slow
def test_downstream_rows_on_another_build_get_tables_of_their_own(tmp_path):
    """Rows on a published rebuild of the current version (another CPU's bytes) are current:
    their downstream tables say so and name the datasets; their clustering rows stay out of
    the ARI tables, which measure each version itself, in a section of their own."""
    import dataclasses

    from mbbench.board.page import render_markdown
    from mbbench.evaluation.clustering import run_clustering

    rows = run(tmp_path) + run_clustering(["kmeans-taat"], ["toy-tiered"],
                                          results=tmp_path / "r.jsonl", progress=False)
    hopper = {"task": "hopper", "preset": "standard", "variant": "mixed"}
    entries = {"mbbench/hopper/standard-mixed-v1": {"sha256": "board", **hopper},
               "mbbench/hopper/standard-mixed-v2": {
                   "sha256": "rebuilt", "rebuild_of": "mbbench/hopper/standard-mixed-v1",
                   **hopper}}

    def on(sha: str, version: int, row):
        return dataclasses.replace(row, dataset=f"mbbench/hopper/standard-mixed-v{version}",
                                   dataset_sha256=sha, **hopper)

    board = [on("board", 1, r) for r in rows if r.kind == "clustering"]
    rebuilt = [dataclasses.replace(on("rebuilt", 2, r), ari=0.25) if r.kind == "clustering"
               else on("rebuilt", 2, r) for r in rows]
    text = render_markdown(board + rebuilt, figure=None, manifest=entries)
    assert "## Stale rows" not in text
    assert "### BC on the clusters of oracle, 40 steps, on other builds" in text
    assert "Datasets: `mbbench/hopper/standard-mixed-v2` (other builds of" in text
    ari = text.split("## ARI: mixed")[1].split("##")[0]
    (board_row,) = board
    assert ari.count("| hopper (standard) |") == 1  # the rebuild's 0.25 is not averaged in
    assert f"| hopper (standard) | {board_row.ari:.3f} |" in ari
    apart = text.split("## On other builds")[1].split("\n## ")[0]
    assert "| hopper (standard) | 0.250 |" in apart.split("### ARI: mixed")[1]



@pytest.mark.slow
def test_a_domain_of_one_task_gets_no_average_row_of_its_own(tmp_path):
    """Its average would repeat its task's row (TriFinger Push, alone in its domain); the
    overall average still covers every task, and a domain of two gets its row."""
    import dataclasses

    from mbbench.board import downstream as board

    (oracle,) = run(tmp_path, methods=["oracle"])
    rows = [dataclasses.replace(oracle, task=task, dataset=f"mbbench/{task}/standard-mixed-v0")
            for task in ("hopper", "walker2d", "door")]
    section = "\n".join(board.downstream_section(rows))
    assert "| *locomotion average* |" in section
    assert "*hand average*" not in section
    assert section.count("| **average** |") == 1

def test_a_long_budget_is_also_read_at_the_standard_checkpoint_of_its_curves():
    """Uni* - Multi at 5,000 steps from a 200k row's own curves: the best cluster there, not
    the best at the end; a curve without that checkpoint gives nothing."""
    from types import SimpleNamespace

    from mbbench.board import downstream as board

    def curve(at_5k: float, final: float) -> dict:
        return {"curve": [{"step": 5_000, "score": at_5k}, {"step": 200_000, "score": final}]}

    row = SimpleNamespace(downstream={"multi": curve(0.2, 0.7),
                                      "clusters": [curve(0.9, 0.8), curve(0.4, 1.0)]})
    assert board._gap_at(row, 5_000) == pytest.approx(0.7)
    assert board._gap_at(row, 200_000) == pytest.approx(0.3)
    assert board._gap_at(row, 10_000) is None


def test_success_rates_show_beside_the_scores_where_the_env_reports_them():
    """TriFinger's policies hold the cube at the goal or not: their cells add the mean success
    rate; a task without success keeps the plain score."""
    from types import SimpleNamespace

    from mbbench.board import downstream as board

    def row(score: float, **success: float) -> SimpleNamespace:
        return SimpleNamespace(downstream={"multi": {"score": score, **success}})

    assert board._score_cell([row(0.5, success_rate=0.5), row(0.7, success_rate=0.25)],
                             "multi") == "0.600 ± 0.100 (38% success)"
    assert board._score_cell([row(0.5), row(0.7)], "multi") == "0.600 ± 0.100"


def test_the_command_prints_rows_and_refuses_bad_input_with_exit_2(tmp_path, capsys):
    from mbbench.cli import main

    results = str(tmp_path / "r.jsonl")
    common = ["--dataset", "toy-tiered", "--results", results, "--quiet", "--steps", "20",
              "--eval-every", "10", "--eval-episodes", "2"]
    assert main(["downstream", "--method", "oracle", "--algos", "bc", *common]) == 0
    out = capsys.readouterr().out
    assert "oracle" in out and "Uni*" in out and "ok" in out
    assert main(["downstream", "--method", "oracle", "--algos", "bc,ppo", *common]) == 2
    assert "unknown algorithm 'ppo'" in capsys.readouterr().err
    assert main(["downstream", "--method", "nope", "--algos", "bc", *common]) == 2


@pytest.mark.slow
def test_bc_on_the_best_cluster_beats_bc_on_the_mix(tmp_path):
    """The paper's effect through the whole command: on the tiered toy, Uni* (and Oracle Uni*)
    beat Multi clearly, and Uni-offline finds the expert cluster without online evaluation."""
    (row,) = run(tmp_path, methods=["oracle"], steps=1500, eval_every=500, eval_episodes=16)
    result = row.downstream
    assert result["uni_star"]["score"] > result["multi"]["score"] + 0.2, result
    assert result["uni_offline"]["return_mean"] > result["multi"]["return_mean"] + 8.0
    assert np.isclose(result["oracle_uni_star"]["score"], result["uni_star"]["score"])
