"""The select stage's re-evaluation of contending checkpoints (``Recipe.select_episodes``)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mbbench import tasks
from mbbench.errors import MbbenchError
from mbbench.generate import confirm
from mbbench.generate.confirm import confirm_returns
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
        return {"sha256": job.sha256, "return_mean": truth[job.sha256], "return_std": 1.0,
                "episodes": tasks.get_task(job.task).recipe(job.preset).select_episodes,
                "first_seed": CONFIRM_SEED}

    monkeypatch.setattr(confirm, "evaluate_checkpoint", evaluate)
    override_recipe("hammer", "standard", select_episodes=300)
    return truth, noisy, calls


def test_reevaluating_the_contenders_recovers_the_tiers_noise_hid(fake_evaluations, tmp_path):
    truth, noisy, calls = fake_evaluations
    before = select_policies(noisy, "hammer", "PPO", floor=0.0)
    assert not before["tiers_met"]  # a third of the scale as noise breaks the bands
    confirmed, record = confirm_returns(noisy, "hammer", "standard", 0.0, tmp_path)
    after = select_policies(confirmed, "hammer", "PPO", floor=0.0)
    assert after["tiers_met"] and after["tiers_separated"]
    assert {p["seed"] for p in after["policies"][:2]} == {0, 1}
    # the chosen returns are the re-evaluated ones, and only contenders were evaluated
    assert all(p["return_mean"] == truth[p["sha256"]] for p in after["policies"])
    assert len(calls) == len(set(calls)) < len(noisy) / 2
    assert {c["step"] for c in record["checkpoints"]} and record["episodes"] == 300
    assert all(c["training_return_mean"] != c["return_mean"] for c in record["checkpoints"])
    # what contends after the re-evaluation has been re-evaluated
    assert {c.sha256 for c in contenders(confirmed, "hammer", 0.0)} <= set(calls)


def test_reevaluation_resumes_from_its_cache_and_redoes_other_depths(fake_evaluations, tmp_path,
                                                                  override_recipe):
    truth, noisy, calls = fake_evaluations
    first, _ = confirm_returns(noisy, "hammer", "standard", 0.0, tmp_path)
    n_first = len(calls)
    cache = json.loads((tmp_path / confirm.CACHE).read_text())
    assert len(cache) == n_first
    again, _ = confirm_returns(noisy, "hammer", "standard", 0.0, tmp_path)
    assert again == first and len(calls) == n_first  # a finished stage costs nothing
    override_recipe("hammer", "standard", select_episodes=500)
    confirm_returns(noisy, "hammer", "standard", 0.0, tmp_path)
    assert len(calls) == 2 * n_first  # measured with 300 episodes, not 500: evaluated again
    (tmp_path / confirm.CACHE).write_text("{not json")
    with pytest.raises(MbbenchError, match="confirm.json"):
        confirm_returns(noisy, "hammer", "standard", 0.0, tmp_path)
