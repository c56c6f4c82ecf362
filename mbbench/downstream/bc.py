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

from mbbench.downstream.batches import Transitions
from mbbench.downstream.networks import DeterministicActor
from mbbench.downstream.training import Resume, StepCallback, checked, seeded


@dataclass(frozen=True)
class BCConfig:
    hidden: tuple[int, ...] = (256, 256)  # encoder layer sizes (d3rlpy: [256, 256])
    learning_rate: float = 1e-3  # Adam step size (d3rlpy BCConfig.learning_rate)
    batch_size: int = 100  # transitions per gradient step (d3rlpy BCConfig.batch_size)


def train_bc(data: Transitions, steps: int, seed: int, config: BCConfig = BCConfig(),
             on_step: StepCallback | None = None, resume: Resume | None = None
             ) -> DeterministicActor:
    """``steps`` gradient steps of behaviour cloning; ``on_step(step, loss, actor)`` after each
    (for checkpoints and learning curves). A NaN or infinite loss raises MbbenchError."""
    generator = seeded(seed)
    actor = DeterministicActor(data.observations.shape[1], data.actions.shape[1], config.hidden)
    optimiser = torch.optim.Adam(actor.parameters(), lr=config.learning_rate)
    state = {"actor": actor, "optimiser": optimiser}
    first = resume.restore(generator, state) if resume is not None else 0
    for step in range(first + 1, steps + 1):
        batch = data.sample(config.batch_size, generator)
        loss = torch.mean((actor(batch.observations) - batch.actions) ** 2)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        value = checked(loss, "BC", step)
        if on_step is not None:
            on_step(step, value, actor)
        if resume is not None:
            resume.save(step, generator, state)
    return actor
