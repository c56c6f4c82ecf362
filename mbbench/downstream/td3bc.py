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

from mbbench.downstream.batches import Transitions
from mbbench.downstream.networks import Critic, DeterministicActor, soft_update
from mbbench.downstream.training import Resume, StepCallback, checked, seeded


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


def train_td3bc(data: Transitions, steps: int, seed: int, config: TD3BCConfig = TD3BCConfig(),
                on_step: StepCallback | None = None, resume: Resume | None = None
                ) -> DeterministicActor:
    """``steps`` gradient steps of TD3+BC; ``on_step(step, critic_loss, actor)`` after each."""
    generator = seeded(seed)
    obs_dim, act_dim = data.observations.shape[1], data.actions.shape[1]
    actor = DeterministicActor(obs_dim, act_dim, config.hidden)
    critics = nn.ModuleList(Critic(obs_dim, act_dim, config.hidden)
                            for _ in range(config.n_critics))
    target_actor, target_critics = copy.deepcopy(actor), copy.deepcopy(critics)
    actor_optim = torch.optim.Adam(actor.parameters(), lr=config.actor_learning_rate)
    critic_optim = torch.optim.Adam(critics.parameters(), lr=config.critic_learning_rate)
    state = {"actor": actor, "critics": critics, "target_actor": target_actor,
             "target_critics": target_critics, "actor_optim": actor_optim,
             "critic_optim": critic_optim}
    first = resume.restore(generator, state) if resume is not None else 0
    for step in range(first + 1, steps + 1):
        batch = data.sample(config.batch_size, generator)
        with torch.no_grad():
            noise = (torch.randn(batch.actions.shape, generator=generator)
                     * config.target_smoothing_sigma).clamp(-config.target_smoothing_clip,
                                                            config.target_smoothing_clip)
            next_action = (target_actor(batch.next_observations) + noise).clamp(-1.0, 1.0)
            next_q = torch.stack([c(batch.next_observations, next_action)
                                  for c in target_critics]).min(dim=0).values
            target = batch.rewards + config.gamma * (1.0 - batch.terminals) * next_q
        critic_loss = sum(torch.mean((c(batch.observations, batch.actions) - target) ** 2)
                          for c in critics)
        critic_optim.zero_grad(set_to_none=True)
        critic_loss.backward()
        critic_optim.step()
        value = checked(critic_loss, "TD3+BC", step, "critic loss")
        if step % config.update_actor_interval == 0:
            action = actor(batch.observations)
            q = critics[0](batch.observations, action)
            lam = config.alpha / q.abs().mean().detach()
            actor_loss = -lam * q.mean() + torch.mean((action - batch.actions) ** 2)
            actor_optim.zero_grad(set_to_none=True)
            actor_loss.backward()
            actor_optim.step()
            soft_update(target_critics, critics, config.tau)
            soft_update(target_actor, actor, config.tau)
        if on_step is not None:
            on_step(step, value, actor)
        if resume is not None:
            resume.save(step, generator, state)
    return actor
