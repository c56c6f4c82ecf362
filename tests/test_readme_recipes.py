"""The README's three recipes (add a method, a task, a downstream algorithm), run as written."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_block(name: str, language: str = "python") -> str:
    """The code block under ``<!-- example: NAME -->`` in the README."""
    pattern = rf"<!-- example: {name} -->\s*```{language}\n(.*?)```"
    match = re.search(pattern, README.read_text(), re.S)
    assert match, f"README lost its {name} example"
    return match.group(1)


def run_block(name: str) -> dict:
    namespace: dict = {"__name__": f"readme_{name.replace('-', '_')}"}
    exec(compile(readme_block(name), f"README-{name}", "exec"), namespace)
    return namespace


def test_the_method_recipe_fits_in_20_lines_scores_and_passes_the_conformance_suite(toy):
    from mbbench.conformance import CHECKS, check_method
    from mbbench.evaluation.evaluate import evaluate

    assert len(readme_block("custom-method").strip().splitlines()) <= 22
    namespace = run_block("custom-method")
    row = evaluate("my-taat-ward", toy)
    assert row.status == "ok" and row.ari > 0.95
    check_method("my-taat-ward")  # every check, the one-trajectory dataset included
    check_method(namespace["MyTAATAgglomerative"])
    assert len(CHECKS) >= 10


def test_the_task_recipe_adds_a_task_that_builds_rolls_out_and_joins_its_domain(request):
    from mbbench import tasks
    from mbbench.board.markdown import domain_of
    from mbbench.generate.rollout import run_episodes

    request.addfinalizer(lambda: tasks.TASKS.pop("swimmer", None))  # the block adds to it
    run_block("custom-task")
    task = tasks.get_task("swimmer")
    assert task.recipe("smoke").algorithm == "PPO" and domain_of("swimmer") == "locomotion"
    rng = np.random.default_rng(0)
    episodes = run_episodes(task, lambda obs: rng.uniform(-1, 1, (len(obs), 2)), first_seed=0,
                            sigma=0.0, n_envs=2, n_episodes=2)
    assert episodes.data.n_episodes == 2 and episodes.data.n_transitions == 2 * 1000
    with pytest.raises(Exception, match="unknown domain 'space'"):
        tasks.Task("moon", "Moon-v0", "space", None, None, "")


def test_the_algorithm_recipe_trains_on_the_tiered_toy_and_is_labelled_on_the_board(
        tmp_path, monkeypatch, request):
    from mbbench.board.downstream import downstream_section
    from mbbench.evaluation.budgets import BUDGETS
    from mbbench.evaluation.downstream import run_downstream
    from mbbench.offline_rl import algorithms

    (tmp_path / "my_algorithms.py").write_text(readme_block("custom-algorithm"))
    monkeypatch.syspath_prepend(str(tmp_path))
    request.addfinalizer(lambda: algorithms.ALGORITHMS.pop("l1bc", None))  # it adds to it
    monkeypatch.delitem(sys.modules, "my_algorithms", raising=False)
    import my_algorithms  # noqa: F401  (the block registers itself)

    assert "l1bc" in algorithms.ALGORITHMS
    monkeypatch.setitem(BUDGETS, "tiny", {"steps": 20, "eval_every": 10, "eval_episodes": 2,
                                          "curve_episodes": 2})
    rows = run_downstream(["oracle"], ["toy-tiered"], ["l1bc"], budget="tiny",
                          results=tmp_path / "rows.jsonl", progress=False,
                          report=lambda line: None)
    assert [r.status for r in rows] == ["ok"]
    assert any(line.startswith("### L1-BC on the clusters of oracle")
               for line in downstream_section(rows))
