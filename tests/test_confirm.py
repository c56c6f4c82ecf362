"""The select stage's re-evaluation of contending checkpoints (``Recipe.select_episodes``)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mbbench import tasks
from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.generate import confirm
from mbbench.generate.confirm import confirm_returns
from mbbench.generate.rollout import Rollouts
from mbbench.generate.selection import Checkpoint, contenders, select_policies
from mbbench.tasks import CONFIRM_SEED

FINALS = (1000, 980, 700, 690, 400, 380)


def true_and_noisy(seed=3):
    """Six rising learning curves, and their estimates with a third of the scale as noise."""
    rng = np.random.default_rng(seed)
    truth = [Checkpoint(s, k * 100, final * k / 10, 5.0, f"w{s}-{k}", f"sha{s}-{k}")
             for s, final in enumerate(FINALS) for k in range(11)]
    noisy = [dataclasses.replace(c, return_mean=c.return_mean + rng.normal(0, 330) * (c.step > 0))
             for c in truth]
    return {c.sha256: c.return_mean for c in truth}, noisy


@pytest.fixture
def fake_evaluations(monkeypatch, override_recipe):
    """evaluate_checkpoint answers with the true return and counts its calls."""
    truth, noisy = true_and_noisy()
    calls = []

    def evaluate(job):
        calls.append(job.sha256)
        recipe = tasks.get_task(job.task).recipe(job.preset)
        return {"sha256": job.sha256, "return_mean": truth[job.sha256], "return_std": 1.0,
                "episodes": recipe.select_episodes, "first_seed": CONFIRM_SEED,
                "sigma": recipe.exploration_sigma}

    monkeypatch.setattr(confirm, "evaluate_checkpoint", evaluate)
    override_recipe("hammer", "standard", select_episodes=300)
    return truth, noisy, calls


def test_reevaluating_the_contenders_recovers_the_tiers_noise_hid(fake_evaluations, tmp_path):
    truth, noisy, calls = fake_evaluations
    before = select_policies(noisy, "hammer", "PPO", floor=0.0)
    assert not before["tiers_met"]  # a third of the scale as noise breaks the bands
    confirmed, record = confirm_returns(noisy, "hammer", "standard", tmp_path)
    after = select_policies(confirmed, "hammer", "PPO", floor=0.0)
    assert after["tiers_met"] and after["tiers_separated"]
    assert {p["seed"] for p in after["policies"][:2]} == {0, 1}
    # the chosen returns are the re-evaluated ones, and only contenders were evaluated
    assert all(p["return_mean"] == truth[p["sha256"]] for p in after["policies"])
    assert len(calls) == len(set(calls))
    trained = [c for c in noisy if c.step > 0]  # (the 6 untrained networks set the floor)
    assert len([s for s in calls if s in {c.sha256 for c in trained}]) < len(trained) / 2
    assert {c["step"] for c in record["checkpoints"]} and record["episodes"] == 300
    assert all(c["training_return_mean"] != c["return_mean"] for c in record["checkpoints"]
               if c["step"] > 0)
    # what contends after the re-evaluation has been re-evaluated
    assert {c.sha256 for c in contenders(confirmed, "hammer", 0.0)} <= set(calls)


def test_reevaluation_resumes_from_its_cache_and_redoes_other_depths(fake_evaluations, tmp_path,
                                                                  override_recipe):
    truth, noisy, calls = fake_evaluations
    first, _ = confirm_returns(noisy, "hammer", "standard", tmp_path)
    n_first = len(calls)
    cache = json.loads((tmp_path / confirm.CACHE).read_text())
    assert len(cache) == n_first
    again, _ = confirm_returns(noisy, "hammer", "standard", tmp_path)
    assert again == first and len(calls) == n_first  # a finished stage costs nothing
    override_recipe("hammer", "standard", select_episodes=500)
    confirm_returns(noisy, "hammer", "standard", tmp_path)
    assert len(calls) == 2 * n_first  # measured with 300 episodes, not 500: evaluated again
    (tmp_path / confirm.CACHE).write_text("{not json")
    with pytest.raises(MbbenchError, match="confirm.json"):
        confirm_returns(noisy, "hammer", "standard", tmp_path)


def test_a_cached_result_counts_only_under_the_same_noise(fake_evaluations, tmp_path,
                                                          override_recipe):
    truth, noisy, calls = fake_evaluations
    confirm_returns(noisy, "hammer", "standard", tmp_path)
    n_first = len(calls)
    override_recipe("hammer", "standard", select_episodes=300, exploration_sigma=0.1)
    confirm_returns(noisy, "hammer", "standard", tmp_path)
    assert len(calls) == 2 * n_first


def test_the_untrained_networks_are_measured_where_they_set_the_floor(fake_evaluations,
                                                                      tmp_path, override_recipe):
    truth, noisy, calls = fake_evaluations
    step0 = {c.sha256 for c in noisy if c.step == 0}
    confirm_returns(noisy, "hammer", "standard", tmp_path / "untrained-floor")
    assert step0 <= set(calls)  # hammer's tier floor is the untrained return
    calls.clear()
    override_recipe("hopper", "standard", select_episodes=300)
    confirm_returns(noisy, "hopper", "standard", tmp_path / "reference-floor")
    assert not step0 & set(calls)  # hopper's floor is D4RL's random reference


def test_contenders_are_evaluated_as_behaviour_policies(monkeypatch, override_recipe):
    seen = {}

    def fake_evaluate_policy(task, recipe, weights, n_episodes, first_seed, sigma):
        seen.update(n=n_episodes, first_seed=first_seed, sigma=sigma)
        two_steps = Trajectories.from_arrays(
            np.zeros((2, 1)), np.zeros((2, 1)), [1.0, 3.0], np.zeros((2, 1)), [True, True],
            [False, False], [0, 1, 2])  # two one-step episodes returning 1 and 3
        return Rollouts(two_steps, np.array([0, 1]), np.array([True, False]))

    monkeypatch.setattr(confirm, "evaluate_policy", fake_evaluate_policy)
    monkeypatch.setattr(confirm, "check_policy_file", lambda weights, sha: None)
    override_recipe("hopper", "standard", select_episodes=7)
    result = confirm.evaluate_checkpoint(confirm.ConfirmJob("hopper", "standard", "w", "s"))
    sigma = tasks.get_task("hopper").recipe("standard").exploration_sigma
    assert seen == {"n": 7, "first_seed": CONFIRM_SEED, "sigma": sigma} and sigma > 0
    assert result["return_mean"] == 2.0 and result["sigma"] == sigma
    assert result["success_rate"] == 0.5
