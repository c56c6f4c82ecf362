"""Behaviour cloning, the lean torch version of d3rlpy 2.8's ``BC`` (deterministic policy).

d3rlpy's defaults, which this module copies: an MLP encoder of 256 x 256 ReLU units, a linear
head squashed by tanh, the mean squared error between the squashed output and the dataset
action, Adam with learning rate 1e-3, minibatches of 100 transitions drawn with replacement.
One thread per process (``torch.set_num_threads(1)``): on a 2-core CPU two such processes side
by side beat one process using both cores.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from mbbench.offline_rl.batches import Transitions
from mbbench.offline_rl.networks import DeterministicActor, adam


@dataclass(frozen=True)
class BCConfig:
    hidden: tuple[int, ...] = (256, 256)  # encoder layer sizes (d3rlpy: [256, 256])
    learning_rate: float = 1e-3  # Adam step size (d3rlpy BCConfig.learning_rate)
    batch_size: int = 100  # transitions per gradient step (d3rlpy BCConfig.batch_size)


class BCLearner:
    """Behaviour cloning's network, optimiser and gradient step (see :class:`~.training.
    Learner`)."""

    name, loss_name = "BC", "loss"

    def __init__(self, obs_dim: int, act_dim: int, config: BCConfig = BCConfig()):
        self.actor = DeterministicActor(obs_dim, act_dim, config.hidden)
        self.optimiser = adam(self.actor.parameters(), lr=config.learning_rate)

    def update(self, batch: Transitions, step: int, generator: torch.Generator) -> torch.Tensor:
        loss = torch.mean((self.actor(batch.observations) - batch.actions) ** 2)
        self.optimiser.zero_grad(set_to_none=True)
        loss.backward()
        self.optimiser.step()
        return loss.detach()
