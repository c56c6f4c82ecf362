"""The budget ladder (`mbbench analyze budget`): its schedule, its resume, its summary rules."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mbbench.analyze import budget
from mbbench.errors import MbbenchError
from mbbench.evaluation import budgets
from mbbench.evaluation.scores import curve_summary
from mbbench.offline_rl.policy import TrainingSpec


def test_the_ladder_is_a_1_2_5_series_cut_at_the_budget():
    assert budgets.ladder(50_000) == [1_000, 2_000, 5_000, 10_000, 20_000, 50_000]
    assert budgets.ladder(200_000)[-3:] == [50_000, 100_000, 200_000]
    assert budgets.ladder(1_500) == [1_000, 1_500]
    assert budgets.ladder(500) == [500]
    spec = budgets.ladder_spec("iql", 50_000)
    assert spec.checkpoints == budgets.ladder(50_000)
    assert spec.curve_episodes == spec.eval_episodes == budgets.LADDER_EPISODES


def test_explicit_checkpoints_are_checked_and_keep_old_identities():
    with pytest.raises(MbbenchError, match="checkpoint_steps must increase"):
        TrainingSpec("bc", steps=100, checkpoint_steps=(50, 20))
    with pytest.raises(MbbenchError, match="checkpoint_steps must increase"):
        TrainingSpec("bc", steps=100, checkpoint_steps=(50, 100))
    with pytest.raises(MbbenchError, match="replace eval_every"):
        TrainingSpec("bc", steps=100, eval_every=10, checkpoint_steps=(50,))
    # a spec without explicit checkpoints has the identity it had before the field existed
    assert "checkpoint_steps" not in TrainingSpec("bc", steps=100, eval_every=10).to_dict()
    assert TrainingSpec("bc", 100, checkpoint_steps=(10, 50)).to_dict()["checkpoint_steps"] \
        == [10, 50]


def test_parse_steps_overrides_the_defaults_and_names_a_bad_pair():
    assert budget.parse_steps("bc=1000") == {**budget.DEFAULT_STEPS, "bc": 1000}
    assert budget.parse_steps(None) == budget.DEFAULT_STEPS
    with pytest.raises(MbbenchError, match="'sac=10'"):
        budget.parse_steps("sac=10")


def test_the_plateau_is_the_first_checkpoint_near_the_best_score_from_there_on():
    steps = [1_000, 2_000, 5_000, 10_000, 20_000, 50_000]
    assert budget.plateau(steps, [0.1, 0.5, 0.8, 0.83, 0.79, 0.86]) == 10_000
    assert budget.plateau(steps, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]) == 50_000  # still climbing
    assert budget.plateau(steps, [0.2, 0.9, 0.5, 0.5, 0.5, 0.5]) == 2_000  # nothing later is better
    assert budget.plateau(steps, [0.1, 0.5, 0.8, 0.83, 0.79, 0.86], tolerance=0.0) == 50_000
    with pytest.raises(MbbenchError, match="one score per checkpoint"):
        budget.plateau(steps, [0.1])
    assert curve_summary([0.2, 0.9, 0.5, 0.4]) == pytest.approx(
        {"final": 0.4, "last3": 0.6, "best": 0.9})


def _frame(curves: dict[str, list[float]], steps: list[int]) -> pd.DataFrame:
    rows = [{"task": "t", "algorithm": "bc", "seed": 0, "behaviour": b, "step": s, "score": v}
            for b, scores in curves.items() for s, v in zip(steps, scores, strict=True)]
    return pd.DataFrame(rows)


def test_the_table_measures_the_gap_its_sign_and_the_order_of_the_behaviours():
    steps = [1_000, 5_000, 50_000]
    frame = _frame({"multi": [0.1, 0.2, 0.9], "0": [0.5, 1.0, 0.6], "1": [0.1, 0.4, 0.8],
                    "2": [0.0, 0.1, 0.7]}, steps)
    row = budget.ladder_table(frame).iloc[0]
    assert row["gap_short"] == pytest.approx(0.8) and row["gap_long"] == pytest.approx(-0.1)
    assert not row["sign_holds"]
    assert row["tau"] == pytest.approx(-1 / 3)  # 0 > 1 > 2 at 5k, 1 > 2 > 0 at 50k
    assert row["multi_plateau"] == 50_000 and row["largest"] == 50_000
    assert row["uni_plateau"] == 5_000  # the best behaviour is best at 5k
    # a group with a missing checkpoint or a missing policy (one still training) is left out
    assert budget.ladder_table(frame[(frame["behaviour"] != "2") | (frame["step"] < 50_000)]
                               ).empty
    assert budget.ladder_table(frame[frame["behaviour"] != "2"], planned={("t", "bc"): 4}).empty


def test_the_budget_an_algorithm_needs_is_its_latest_plateau_over_tasks():
    steps = [1_000, 5_000, 50_000]
    weak = [0.0, 0.1, 0.2]  # a second behaviour, below the best at every checkpoint
    frames = [_frame({"multi": [0.1, 0.9, 0.9], "0": [0.8, 0.8, 0.8], "1": weak}, steps
                     ).assign(task="a"),
              _frame({"multi": [0.1, 0.5, 0.9], "0": [0.9, 0.9, 0.9], "1": weak}, steps
                     ).assign(task="b"),
              _frame({"multi": [0.5, 0.5, 0.5], "0": [0.1, 1.0, 1.0], "1": weak}, steps
                     ).assign(task="a", algorithm="iql")]
    needed = budget.budget_needed(budget.ladder_table(pd.concat(frames))).set_index("algorithm")
    assert needed.loc["bc", "tasks"] == ["a", "b"]
    assert needed.loc["bc", "budget"] == 50_000 and needed.loc["bc", "climbing"] == ["b"]
    assert needed.loc["iql", "budget"] == 5_000 and needed.loc["iql", "climbing"] == []


@pytest.mark.slow
def test_a_ladder_cut_off_and_resumed_ends_where_an_uninterrupted_one_would(
        tmp_path, monkeypatch):
    from mbbench.offline_rl import policy

    monkeypatch.setattr(budgets, "LADDER_STEPS", (10, 20, 50))
    monkeypatch.setattr(budget, "SHORT_BUDGET", 20)
    steps = {"bc": 25}
    whole = budget.budget_ladder(["toy-tiered"], ["bc"], tmp_path / "whole", steps=steps,
                                 episodes=2, report=lambda line: None, progress=False)
    assert sorted(set(whole["step"])) == [10, 20, 25]
    assert set(whole["behaviour"]) == {"multi", *map(str, range(6))}

    evaluate, calls = policy.evaluate_online, []

    def interrupted(task, act, episodes):
        calls.append(1)
        if len(calls) == 2:  # the first policy dies at its 20-step checkpoint
            raise RuntimeError("killed")
        return evaluate(task, act, episodes)

    monkeypatch.setattr(policy, "evaluate_online", interrupted)
    cut = budget.budget_ladder(["toy-tiered"], ["bc"], tmp_path / "cut", steps=steps,
                               episodes=2, report=lambda line: None, progress=False)
    assert cut["behaviour"].nunique() == 6  # one policy failed and is left out
    partial = list((tmp_path / "cut" / "budget.jsonl.policies").glob("*.partial.pt"))
    assert len(partial) == 1  # its state at 10 steps waits for the rerun
    evaluations = len(calls)
    shown = budget.budget_ladder(["toy-tiered"], ["bc"], tmp_path / "cut", steps=steps,
                                 episodes=2, report=lambda line: None, progress=False,
                                 train=False)
    assert len(calls) == evaluations and shown.equals(cut)  # nothing trained: the same six

    calls.clear()
    monkeypatch.setattr(policy, "evaluate_online",
                        lambda task, act, episodes: calls.append(1) or evaluate(task, act,
                                                                                episodes))
    resumed = budget.budget_ladder(["toy-tiered"], ["bc"], tmp_path / "cut", steps=steps,
                                   episodes=2, report=lambda line: None, progress=False)
    assert len(calls) == 2  # only the 20- and 25-step checkpoints of the resumed policy
    assert not list((tmp_path / "cut" / "budget.jsonl.policies").glob("*.partial.pt"))
    key = ["behaviour", "step"]
    pd.testing.assert_frame_equal(resumed.sort_values(key).reset_index(drop=True),
                                  whole.sort_values(key).reset_index(drop=True))
    assert (tmp_path / "cut" / "budget-toy.png").stat().st_size > 1000
    page = (tmp_path / "cut" / "budget.md").read_text()
    assert "| toy | bc | 1 | 25 |" in page
    assert np.isfinite(pd.read_csv(tmp_path / "cut" / "budget.csv")["score"]).all()


def test_the_long_budget_is_the_ladders_spec_per_algorithm():
    for algorithm, steps in budgets.LONG_STEPS.items():
        spec = budgets.spec_for(algorithm, budgets.LONG)
        assert spec.to_dict() == budgets.ladder_spec(algorithm, steps).to_dict()
    assert budgets.spec_for("bc", "long", steps=300).checkpoints == [300]
    assert budgets.spec_for("bc", "long", eval_episodes=3).curve_episodes == 3
    with pytest.raises(MbbenchError, match="eval_every does not apply"):
        budgets.spec_for("bc", "long", eval_every=1000)
    with pytest.raises(MbbenchError, match="known: smoke, standard, paper, long"):
        budgets.spec_for("bc", "week")


@pytest.mark.slow
def test_a_long_downstream_run_takes_the_ladders_policies_instead_of_training(
        tmp_path, monkeypatch):
    """The ladder's Multi and behaviour policies are the long budget's: a downstream run of
    the oracle on the same dataset trains nothing, copies them into its own store, and its
    scores are the ladder's."""
    from mbbench.evaluation import downstream

    monkeypatch.setattr(budgets, "LADDER_STEPS", (10, 20, 50))
    frame = budget.budget_ladder(["toy-tiered"], ["bc"], tmp_path / "ladder", steps={"bc": 25},
                                 episodes=2, report=lambda line: None, progress=False)

    def no_training(*args, **kwargs):
        raise AssertionError("a policy was trained although the ladder has it")

    monkeypatch.setattr(downstream, "train_and_evaluate", no_training)
    (row,) = downstream.run_downstream(
        ["oracle"], ["toy-tiered"], ["bc"], budget="long", steps=25, eval_episodes=2,
        results=tmp_path / "board.jsonl", reuse=[tmp_path / "ladder" / "budget.jsonl"],
        progress=False, report=lambda line: None)
    assert row.ok, row.error
    multi = frame[(frame["behaviour"] == "multi") & (frame["step"] == 25)]["score"]
    assert row.downstream["multi"]["score"] == pytest.approx(float(multi.iloc[0]))
    assert [p["step"] for p in row.downstream["multi"]["curve"]] == [10, 20, 25]
    assert len(list((tmp_path / "board.jsonl.policies").glob("*.json"))) == 7
