"""Behaviour cloning, the lean torch version of d3rlpy 2.8's ``BC`` (deterministic policy).

d3rlpy's defaults, which this module copies: an MLP encoder of 256 x 256 ReLU units, a linear
head squashed by tanh, the mean squared error between the squashed output and the dataset
action, Adam with learning rate 1e-3, minibatches of 100 transitions drawn with replacement.
One thread per process (``torch.set_num_threads(1)``): on a 2-core CPU two such processes side
by side beat one process using both cores.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from mbbench.downstream.batches import Transitions
from mbbench.errors import MbbenchError


@dataclass(frozen=True)
class BCConfig:
    hidden: tuple[int, ...] = (256, 256)  # encoder layer sizes (d3rlpy: [256, 256])
    learning_rate: float = 1e-3  # Adam step size (d3rlpy BCConfig.learning_rate)
    batch_size: int = 100  # transitions per gradient step (d3rlpy BCConfig.batch_size)


def mlp(in_dim: int, hidden: tuple[int, ...]) -> nn.Sequential:
    """d3rlpy's default vector encoder: Linear + ReLU per hidden layer."""
    layers: list[nn.Module] = []
    for size in hidden:
        layers += [nn.Linear(in_dim, size), nn.ReLU()]
        in_dim = size
    return nn.Sequential(*layers)


class DeterministicActor(nn.Module):
    """MLP encoder, linear head, tanh: d3rlpy's ``DeterministicPolicy`` on a vector encoder."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.encoder = mlp(obs_dim, hidden)
        self.head = nn.Linear(hidden[-1], act_dim)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.head(self.encoder(observations)))

    @torch.no_grad()
    def act(self, observations: np.ndarray) -> np.ndarray:
        """Deterministic actions for a batch of observations (the evaluation policy)."""
        obs = torch.as_tensor(np.asarray(observations, dtype=np.float32))
        return self(obs).numpy()


def train_bc(data: Transitions, steps: int, seed: int, config: BCConfig = BCConfig(),
             on_step: Callable[[int, float, DeterministicActor], None] | None = None
             ) -> DeterministicActor:
    """``steps`` gradient steps of behaviour cloning; ``on_step(step, loss, actor)`` after each
    (for checkpoints and learning curves). A NaN or infinite loss raises MbbenchError."""
    generator = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)  # the layers' initialisation
    actor = DeterministicActor(data.observations.shape[1], data.actions.shape[1], config.hidden)
    optimiser = torch.optim.Adam(actor.parameters(), lr=config.learning_rate)
    for step in range(1, steps + 1):
        batch = data.sample(config.batch_size, generator)
        loss = torch.mean((actor(batch.observations) - batch.actions) ** 2)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        value = float(loss.detach())
        if not math.isfinite(value):
            raise MbbenchError(f"BC diverged: loss {value} at gradient step {step}")
        if on_step is not None:
            on_step(step, value, actor)
    return actor
