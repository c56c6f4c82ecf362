"""TD3+BC (Fujimoto & Gu, 2021), the lean torch version of d3rlpy 2.8's ``TD3PlusBC``.

d3rlpy's defaults and update rule, in the order a gradient step runs them:

1. critics (2 Q-networks, 256 x 256 ReLU on [s, a]): target action = the target actor's
   action plus N(0, 0.2) clipped to +-0.5, clipped to [-1, 1]; target = min of the target
   critics; loss = the sum over critics of the mean squared TD error, Adam 3e-4;
2. every second step, the actor (the deterministic tanh policy of :mod:`.bc`):
   ``lambda = alpha / mean |Q1(s, pi(s))|`` (detached, alpha = 2.5), loss
   ``-lambda * mean Q1(s, pi(s)) + mean (pi(s) - a)^2``, Adam 3e-4; then both targets move
   towards the online networks by tau = 0.005.

Batches of 256 transitions drawn with replacement, gamma 0.99.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from torch import nn

from mbbench.offline_rl.batches import Transitions
from mbbench.offline_rl.networks import Critic, DeterministicActor, adam, soft_update


@dataclass(frozen=True)
class TD3BCConfig:
    hidden: tuple[int, ...] = (256, 256)  # actor and critic layer sizes (d3rlpy: [256, 256])
    actor_learning_rate: float = 3e-4  # d3rlpy TD3PlusBCConfig.actor_learning_rate
    critic_learning_rate: float = 3e-4  # d3rlpy TD3PlusBCConfig.critic_learning_rate
    batch_size: int = 256  # transitions per gradient step
    gamma: float = 0.99  # discount
    tau: float = 0.005  # target networks' soft-update rate
    n_critics: int = 2  # Q-networks; the target takes their minimum
    target_smoothing_sigma: float = 0.2  # std of the target action's noise
    target_smoothing_clip: float = 0.5  # the noise is clipped to +-this
    alpha: float = 2.5  # weight of the Q term against the BC term
    update_actor_interval: int = 2  # actor and target updates every this many steps


class TD3BCLearner:
    """TD3+BC's networks, optimisers and gradient step (see :class:`~.training.Learner`)."""

    name, loss_name = "TD3+BC", "critic loss"

    def __init__(self, obs_dim: int, act_dim: int, config: TD3BCConfig = TD3BCConfig()):
        self.config = config
        self.actor = DeterministicActor(obs_dim, act_dim, config.hidden)
        self.critics = nn.ModuleList(Critic(obs_dim, act_dim, config.hidden)
                                     for _ in range(config.n_critics))
        self.target_actor = copy.deepcopy(self.actor)
        self.target_critics = copy.deepcopy(self.critics)
        self.actor_optim = adam(self.actor.parameters(),
                                            lr=config.actor_learning_rate)
        self.critic_optim = adam(self.critics.parameters(),
                                             lr=config.critic_learning_rate)

    def update(self, batch: Transitions, step: int, generator: torch.Generator) -> torch.Tensor:
        config = self.config
        with torch.no_grad():
            noise = (torch.randn(batch.actions.shape, generator=generator)
                     * config.target_smoothing_sigma).clamp(-config.target_smoothing_clip,
                                                            config.target_smoothing_clip)
            next_action = (self.target_actor(batch.next_observations) + noise).clamp(-1.0, 1.0)
            next_q = torch.stack([c(batch.next_observations, next_action)
                                  for c in self.target_critics]).min(dim=0).values
            target = batch.rewards + config.gamma * (1.0 - batch.terminals) * next_q
        critic_loss = sum(torch.mean((c(batch.observations, batch.actions) - target) ** 2)
                          for c in self.critics)
        self.critic_optim.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optim.step()
        if step % config.update_actor_interval == 0:
            action = self.actor(batch.observations)
            q = self.critics[0](batch.observations, action)
            lam = config.alpha / q.abs().mean().detach()
            actor_loss = -lam * q.mean() + torch.mean((action - batch.actions) ** 2)
            self.actor_optim.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_optim.step()
            soft_update(self.target_critics, self.critics, config.tau)
            soft_update(self.target_actor, self.actor, config.tau)
        return critic_loss.detach()
