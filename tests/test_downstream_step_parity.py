"""Update-level parity with d3rlpy 2.8: from the same weights and minibatches, each lean
learner and d3rlpy's implementation of the algorithm must end with the same weights. Scores
after training cannot show this (seeds change initialisations and draws), so a disagreement of
scores is settled here: equal weights mean the update rules are the same, and what remains is
seed spread. Where a step draws noise (TD3+BC's target smoothing, CRR's sampled actions), d3rlpy
is handed the very draws ours makes, in the order it asks for them."""

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import torch

from mbbench.offline_rl.algorithms import ALGORITHMS
from mbbench.offline_rl.batches import Transitions

HIDDEN = (16, 16)
BATCH = 32
STEPS = 40


@dataclasses.dataclass(frozen=True)
class Pairing:
    """How one algorithm's learner (its record in ``ALGORITHMS``) lines up with d3rlpy's: the
    small config both run, d3rlpy's extra settings, the d3rlpy module each of the learner's
    networks corresponds to, the loss reported, the noise one step draws (shapes, in d3rlpy's
    order, from [B, A]) and d3rlpy's config fields for its networks' encoders."""

    config: Any
    networks: dict[str, str]  # learner attribute -> d3rlpy impl.modules attribute
    loss: str
    draws: Callable[[int, int], list[tuple[int, ...]]] = lambda batch, act_dim: []
    d3rlpy_settings: tuple[tuple[str, Any], ...] = ()
    encoders: tuple[str, ...] = ("actor_encoder_factory", "critic_encoder_factory")


PAIRINGS = {
    "bc": Pairing(dict(hidden=HIDDEN, batch_size=BATCH),
                  {"actor": "imitator"}, "loss", encoders=("encoder_factory",)),
    "td3bc": Pairing(dict(hidden=HIDDEN, batch_size=BATCH),
                     {"actor": "policy", "target_actor": "targ_policy", "critics": "q_funcs",
                      "target_critics": "targ_q_funcs"}, "critic_loss",
                     draws=lambda b, a: [(b, a)]),  # the target action's smoothing noise
    "iql": Pairing(dict(hidden=HIDDEN, batch_size=BATCH),
                   {"actor": "policy", "critics": "q_funcs", "target_critics": "targ_q_funcs",
                    "value": "value_func"}, "critic_loss",
                   encoders=("actor_encoder_factory", "critic_encoder_factory",
                             "value_encoder_factory")),
    # hard target updates every 10 steps, so that 40 steps test them too
    "crr": Pairing(dict(hidden=HIDDEN, batch_size=BATCH, target_update_interval=10),
                   {"actor": "policy", "target_actor": "targ_policy", "critic": "q_funcs",
                    "target_critic": "targ_q_funcs"}, "critic_loss",
                   # the target's sampled action, then the baseline's 4 per state
                   draws=lambda b, a: [(b, a), (4, b, a)],
                   d3rlpy_settings=(("target_update_interval", 10),)),
}


@pytest.fixture
def transitions() -> Transitions:
    rng = np.random.default_rng(0)
    n, obs_dim, act_dim = 300, 4, 2

    def tensor(*shape):
        return torch.tensor(rng.normal(size=shape), dtype=torch.float32)

    return Transitions(tensor(n, obs_dim), tensor(n, act_dim).clamp(-1.0, 1.0), tensor(n),
                       tensor(n, obs_dim),
                       torch.tensor(rng.random(n) < 0.05, dtype=torch.float32))


def _d3rlpy_twin(algorithm: str, learner, obs_dim: int, act_dim: int):
    """d3rlpy's algorithm on the same layer sizes, its networks set to the learner's; and the
    (ours, theirs) network pairs."""
    d3rlpy = pytest.importorskip("d3rlpy")
    pairing = PAIRINGS[algorithm]
    encoder = d3rlpy.models.VectorEncoderFactory(list(HIDDEN))
    factories = dict.fromkeys(pairing.encoders, encoder)
    config_class = getattr(d3rlpy.algos, ALGORITHMS[algorithm].d3rlpy_config)
    config = config_class(batch_size=BATCH, **factories, **dict(pairing.d3rlpy_settings))
    algo = config.create(device="cpu:0")
    algo.create_impl((obs_dim,), act_dim)
    pairs = [(getattr(learner, ours), getattr(algo.impl.modules, theirs))
             for ours, theirs in pairing.networks.items()]
    with torch.no_grad():
        for ours, theirs in pairs:
            for a, b in zip(ours.parameters(), theirs.parameters(), strict=True):
                b.copy_(a)
    return algo, pairs


def _torch_minibatch(batch: Transitions):
    from d3rlpy.torch_utility import TorchMiniBatch

    column = batch.rewards.unsqueeze(1)
    return TorchMiniBatch(
        observations=batch.observations, actions=batch.actions, rewards=column,
        next_observations=batch.next_observations, next_actions=batch.actions,
        returns_to_go=torch.zeros_like(column), terminals=batch.terminals.unsqueeze(1),
        intervals=torch.ones_like(column), device="cpu:0")


#: every algorithm with a d3rlpy counterpart must take its gradient steps
WITH_D3RLPY = [name for name, record in ALGORITHMS.items() if record.d3rlpy_config]


def test_every_algorithm_with_a_d3rlpy_counterpart_has_a_pairing():
    assert set(PAIRINGS) == set(WITH_D3RLPY), "add a Pairing for every such algorithm"


@pytest.mark.parametrize("algorithm", WITH_D3RLPY)
def test_the_learner_takes_the_same_gradient_steps_as_d3rlpy(algorithm, transitions,
                                                               monkeypatch):
    pairing, record = PAIRINGS[algorithm], ALGORITHMS[algorithm]
    torch.manual_seed(0)
    obs_dim, act_dim = transitions.observations.shape[1], transitions.actions.shape[1]
    learner = record.learner(obs_dim, act_dim, record.config(**pairing.config))
    algo, pairs = _d3rlpy_twin(algorithm, learner, obs_dim, act_dim)
    initial_head = learner.actor.head.weight.detach().clone()
    generator = torch.Generator().manual_seed(1)
    for step in range(1, STEPS + 1):
        batch = transitions.sample(BATCH, generator)
        # the draws ours is about to make, replayed from a copy of its generator, become the
        # draws d3rlpy's step asks torch's global stream for (TD3+BC: torch.randn; CRR: the
        # Normal's rsample); a draw more or fewer than ours fails the test
        replay = torch.Generator()
        replay.set_state(generator.get_state())
        queue = [torch.randn(shape, generator=replay)
                 for shape in pairing.draws(BATCH, act_dim)]
        ours = float(learner.update(batch, step, generator))
        with monkeypatch.context() as patch:
            patch.setattr(torch, "randn", lambda *args, take=queue.pop, **kwargs: take(0))
            patch.setattr(torch.distributions.normal, "_standard_normal",
                          lambda *args, take=queue.pop, **kwargs: take(0))
            theirs = algo.impl.update(_torch_minibatch(batch), step)[pairing.loss]
        assert not queue, f"d3rlpy drew {len(queue)} fewer noise tensors than ours"
        assert ours == pytest.approx(theirs, rel=1e-5, abs=1e-6), step
    for ours_net, theirs_net in pairs:
        for a, b in zip(ours_net.parameters(), theirs_net.parameters(), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    # the actor moved, so equal weights are not equal by standing still
    assert not torch.allclose(initial_head, learner.actor.head.weight)


def test_a_changed_hyperparameter_breaks_the_parity(transitions, monkeypatch):
    """The comparison can fail: TD3+BC with alpha 2.4 against d3rlpy's 2.5 parts at once."""
    off = dataclasses.replace(
        PAIRINGS["td3bc"], config={**PAIRINGS["td3bc"].config, "alpha": 2.4})
    monkeypatch.setitem(PAIRINGS, "td3bc", off)
    with pytest.raises(AssertionError):
        test_the_learner_takes_the_same_gradient_steps_as_d3rlpy("td3bc", transitions,
                                                                   monkeypatch)
