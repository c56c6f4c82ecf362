"""Update-level parity with d3rlpy 2.8: from the same weights and minibatches, the lean TD3+BC
and d3rlpy's ``TD3PlusBCImpl`` must end with the same weights. Scores after training cannot
show this (seeds change initialisations and draws), so a disagreement of scores is settled
here: equal weights mean the update rules are the same, and what remains is seed spread."""

import numpy as np
import pytest
import torch

from mbbench.downstream.batches import Transitions
from mbbench.downstream.td3bc import TD3BCConfig, TD3BCLearner

HIDDEN = (16, 16)
BATCH = 32


@pytest.fixture
def transitions() -> Transitions:
    rng = np.random.default_rng(0)
    n, obs_dim, act_dim = 300, 4, 2

    def tensor(*shape):
        return torch.tensor(rng.normal(size=shape), dtype=torch.float32)

    return Transitions(tensor(n, obs_dim), tensor(n, act_dim).clamp(-1.0, 1.0), tensor(n),
                       tensor(n, obs_dim),
                       torch.tensor(rng.random(n) < 0.05, dtype=torch.float32))


def _d3rlpy_td3bc(learner: TD3BCLearner, obs_dim: int, act_dim: int):
    """d3rlpy's TD3+BC on the same layer sizes, its four networks set to the learner's."""
    d3rlpy = pytest.importorskip("d3rlpy")
    encoder = d3rlpy.models.VectorEncoderFactory(list(HIDDEN))
    algo = d3rlpy.algos.TD3PlusBCConfig(
        batch_size=BATCH, actor_encoder_factory=encoder, critic_encoder_factory=encoder,
    ).create(device="cpu:0")
    algo.create_impl((obs_dim,), act_dim)
    modules = algo.impl.modules
    pairs = [(learner.actor, modules.policy), (learner.target_actor, modules.targ_policy),
             (learner.critics, modules.q_funcs), (learner.target_critics, modules.targ_q_funcs)]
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


def test_td3bc_takes_the_same_gradient_steps_as_d3rlpy(transitions, monkeypatch):
    torch.manual_seed(0)
    obs_dim, act_dim = transitions.observations.shape[1], transitions.actions.shape[1]
    learner = TD3BCLearner(obs_dim, act_dim, TD3BCConfig(hidden=HIDDEN, batch_size=BATCH))
    algo, pairs = _d3rlpy_td3bc(learner, obs_dim, act_dim)
    initial_head = learner.actor.head.weight.detach().clone()
    generator = torch.Generator().manual_seed(1)
    for step in range(1, 41):
        batch = transitions.sample(BATCH, generator)
        # d3rlpy draws its target noise from torch's global stream: hand it the draw ours makes
        noise_source = torch.Generator()
        noise_source.set_state(generator.get_state())
        noise = torch.randn(batch.actions.shape, generator=noise_source)
        ours = float(learner.update(batch, step, generator))
        with monkeypatch.context() as patch:
            patch.setattr(torch, "randn", lambda *args, drawn=noise, **kwargs: drawn)
            theirs = algo.impl.update(_torch_minibatch(batch), step)["critic_loss"]
        assert ours == pytest.approx(theirs, rel=1e-5, abs=1e-6), step
    for ours_net, theirs_net in pairs:
        for a, b in zip(ours_net.parameters(), theirs_net.parameters(), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    # the actor moved (20 actor steps), so equal weights are not equal by standing still
    assert not torch.allclose(initial_head, learner.actor.head.weight)
