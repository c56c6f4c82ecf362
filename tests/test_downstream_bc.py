"""Behaviour cloning on the toy: clustering pays off downstream, as in the paper."""

import dataclasses

import numpy as np
import pytest
import torch

from mbbench.errors import MbbenchError
from mbbench.offline_rl.algorithms import ALGORITHMS
from mbbench.offline_rl.batches import Transitions
from mbbench.offline_rl.bc import BCConfig
from mbbench.offline_rl.online import evaluate_online
from mbbench.tasks import get_task

train_bc = ALGORITHMS["bc"].train


@pytest.mark.slow
def test_bc_on_the_expert_cluster_beats_bc_on_the_mix(tiered):
    toy = get_task("toy")
    experts = np.flatnonzero(tiered.labels == 0)
    uni = train_bc(Transitions.of_episodes(tiered, experts), steps=1500, seed=0)
    multi = train_bc(Transitions.of_episodes(tiered), steps=1500, seed=0)
    uni_return = evaluate_online(toy, uni.act, n_episodes=16).summary()["return_mean"]
    multi_return = evaluate_online(toy, multi.act, n_episodes=16).summary()["return_mean"]
    expert_data = tiered.episode_returns[experts].mean()
    # the mix averages the tiers' biases: it behaves like an intermediate, the cluster like
    # the expert that generated it
    assert uni_return > multi_return + 8.0, (uni_return, multi_return)
    assert uni_return > expert_data - 4.0, (uni_return, expert_data)


def test_training_is_deterministic_and_reports_each_step(tiered):
    data = Transitions.of_episodes(tiered, np.flatnonzero(tiered.labels == 2))
    losses = []
    a = train_bc(data, steps=50, seed=3, on_step=lambda step, loss, actor: losses.append(loss))
    b = train_bc(data, steps=50, seed=3)
    obs = tiered.observations[:32]
    np.testing.assert_array_equal(a.act(obs), b.act(obs))
    assert len(losses) == 50 and losses[-1] < losses[0]
    assert np.all(np.abs(a.act(obs)) <= 1.0)  # tanh-squashed, as d3rlpy's deterministic BC


def test_divergence_and_empty_clusters_are_clear_errors(tiered):
    with pytest.raises(MbbenchError, match="no transitions"):
        Transitions.of_episodes(tiered, np.array([], dtype=np.int64))
    data = Transitions.of_episodes(tiered)
    poisoned = dataclasses.replace(data, actions=torch.full_like(data.actions, float("inf")))
    with pytest.raises(MbbenchError, match="BC diverged: loss inf at gradient step 1"):
        train_bc(poisoned, steps=5, seed=0, config=BCConfig(batch_size=8))


@pytest.mark.slow
def test_the_torch_bc_agrees_with_d3rlpy_on_the_same_data(tiered):
    """Parity: the lean BC and d3rlpy's BC, same episodes, budget and defaults, score alike."""
    pytest.importorskip("d3rlpy")
    from mbbench.offline_rl.d3rlpy_backend import train_d3rlpy

    toy = get_task("toy")
    experts = np.flatnonzero(tiered.labels == 0)
    ours, theirs = [], []
    for seed in (0, 1):
        actor = train_bc(Transitions.of_episodes(tiered, experts), steps=1500, seed=seed)
        ours.append(evaluate_online(toy, actor.act, n_episodes=16).summary()["return_mean"])
        act = train_d3rlpy("bc", tiered, tiered.rows_of_episodes(experts), 1500, seed)
        theirs.append(evaluate_online(toy, act, n_episodes=16).summary()["return_mean"])
    assert abs(np.mean(ours) - np.mean(theirs)) < 2.5, (ours, theirs)


def test_scores_sit_on_the_datasets_tier_scale(tiered):
    from mbbench.evaluation.scores import d4rl_score, tier_scale

    scale = tier_scale(tiered)
    means = tiered.summary()["mean_return_per_label"]
    assert scale.floor == pytest.approx(min(means.values()))
    assert scale.best == pytest.approx(max(means.values()))
    assert scale.normalise(scale.best) == pytest.approx(1.0)
    assert scale.normalise(scale.floor) == pytest.approx(0.0)
    assert d4rl_score("toy", -10.0) is None
    assert d4rl_score("hopper", 3234.3) == pytest.approx(1.0)
    with pytest.raises(MbbenchError, match="no behaviour-policy table"):
        tier_scale(tiered.with_metadata(policies=[]))


def test_clusters_skip_the_tiny_ones_and_uni_offline_picks_the_best_in_the_data(tiered):
    from mbbench.evaluation.clusters import clusters, uni_offline

    labels = tiered.labels.copy()
    labels[np.flatnonzero(labels == 5)[:1]] = 9  # one episode: under 1% of the transitions
    kept, skipped = clusters(tiered, labels)
    assert [c.label for c in kept] == [0, 1, 2, 3, 4, 5] and list(skipped) == [9]
    assert sum(c.rows.size for c in kept) + skipped[9] == tiered.n_transitions
    best = uni_offline(kept)
    means = tiered.summary()["mean_return_per_label"]
    assert best.label == max(means, key=means.get) and best.mean_return == pytest.approx(
        means[best.label])
    per_step, _ = clusters(tiered, tiered.step_labels())  # per-transition labels work too
    assert [c.rows.size for c in per_step] == [c.rows.size for c in clusters(tiered,
                                                                            tiered.labels)[0]]
    with pytest.raises(MbbenchError, match="7 labels"):
        clusters(tiered, np.zeros(7, dtype=int))


def test_the_d3rlpy_crr_acts_by_its_actors_mean(tiered):
    """Deterministic evaluation on both backends: d3rlpy's own CRR predict draws among sampled
    actions by the critic (two calls differ); the backend plays tanh of the actor's mean."""
    pytest.importorskip("d3rlpy")
    from mbbench.offline_rl.d3rlpy_backend import train_d3rlpy

    act = train_d3rlpy("crr", tiered, None, 20, 0)
    obs = tiered.observations[:32].astype(np.float32)
    np.testing.assert_array_equal(act(obs), act(obs))
    assert np.all(np.abs(act(obs)) < 1.0)
