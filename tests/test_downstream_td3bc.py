"""TD3+BC on the tiered toy: it uses the rewards that BC ignores."""

import dataclasses

import numpy as np
import pytest
import torch

from mbbench.downstream.batches import Transitions
from mbbench.downstream.bc import train_bc
from mbbench.downstream.online import evaluate_online
from mbbench.downstream.td3bc import TD3BCConfig, train_td3bc
from mbbench.errors import MbbenchError
from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.tasks import get_task

TIERED = ToyConfig(layout="tiered", separation=0.5, episodes_per_behaviour=20, seed=4)


@pytest.fixture(scope="module")
def mix():
    torch.set_num_threads(1)
    return Transitions.of_episodes(make_toy_dataset(TIERED))


@pytest.mark.slow
def test_td3bc_on_the_mix_improves_on_bc_on_the_mix(mix):
    """BC on the mix averages the tiers (~-32); TD3+BC's critic steers it towards the experts'
    return or beyond (-9 to -11 for both d3rlpy's TD3PlusBC and this one, seeds 0 and 1)."""
    toy = get_task("toy")
    td3bc = evaluate_online(toy, train_td3bc(mix, steps=1500, seed=0).act, n_episodes=16)
    bc = evaluate_online(toy, train_bc(mix, steps=1500, seed=0).act, n_episodes=16)
    assert td3bc.mean() > bc.mean() + 10.0, (td3bc.mean(), bc.mean())


def test_td3bc_is_deterministic_and_fails_clearly_when_it_diverges(mix):
    losses = []
    a = train_td3bc(mix, steps=20, seed=1, on_step=lambda s, loss, actor: losses.append(loss))
    b = train_td3bc(mix, steps=20, seed=1)
    obs = mix.observations[:16].numpy()
    np.testing.assert_array_equal(a.act(obs), b.act(obs))
    assert len(losses) == 20 and all(np.isfinite(losses))
    poisoned = dataclasses.replace(mix, rewards=torch.full_like(mix.rewards, float("nan")))
    with pytest.raises(MbbenchError, match="TD3\\+BC diverged: critic loss nan at gradient step 1"):
        train_td3bc(poisoned, steps=3, seed=0, config=TD3BCConfig(batch_size=8))
