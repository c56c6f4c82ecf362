"""IQL (Kostrikov et al., 2022), the lean torch version of d3rlpy 2.8's ``IQL``.

d3rlpy's defaults and update rule, in the order a gradient step runs them:

1. critics: two Q-networks (256 x 256 ReLU on [s, a]) regress on ``r + gamma (1 - d) V(s')``
   (the online V, no gradient), and V (256 x 256 on s) on the minimum of the *target*
   Q-networks by the expectile loss ``|tau_e - 1(diff < 0)| diff^2`` with ``tau_e = 0.7``; the
   two losses are summed and share one Adam (3e-4);
2. the actor, a Gaussian whose mean is ``tanh(mu(s))`` and whose log std is one learned vector
   squashed into [-5, 2], maximises ``exp(3 (Q_target_min - V)) ``-weighted (clipped at 100)
   log-likelihood of the dataset actions, Adam 3e-4;
3. the target Q-networks move towards the online ones by tau = 0.005.

Batches of 256 transitions drawn with replacement, gamma 0.99. The evaluation policy is the
deterministic mean ``tanh(mu(s))``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from torch import nn

from mbbench.offline_rl.batches import Transitions
from mbbench.offline_rl.networks import Critic, GaussianActor, adam, mlp, soft_update

MIN_LOGSTD, MAX_LOGSTD = -5.0, 2.0  # d3rlpy IQL's bounds of the actor's log std


@dataclass(frozen=True)
class IQLConfig:
    hidden: tuple[int, ...] = (256, 256)  # actor, critic and value layer sizes
    actor_learning_rate: float = 3e-4  # d3rlpy IQLConfig.actor_learning_rate
    critic_learning_rate: float = 3e-4  # for the Q-networks and V together
    batch_size: int = 256  # transitions per gradient step
    gamma: float = 0.99  # discount
    tau: float = 0.005  # target Q-networks' soft-update rate
    n_critics: int = 2  # Q-networks; V and the advantage use their minimum
    expectile: float = 0.7  # tau_e of V's expectile regression
    weight_temp: float = 3.0  # inverse temperature of the advantage weights
    max_weight: float = 100.0  # the weights are clipped at this


class IQLLearner:
    """IQL's networks, optimisers and gradient step (see :class:`~.training.Learner`)."""

    name, loss_name = "IQL", "critic loss"

    def __init__(self, obs_dim: int, act_dim: int, config: IQLConfig = IQLConfig()):
        self.config = config
        self.actor = GaussianActor(obs_dim, act_dim, config.hidden, MIN_LOGSTD, MAX_LOGSTD,
                                   std_parameter=True)
        self.critics = nn.ModuleList(Critic(obs_dim, act_dim, config.hidden)
                                     for _ in range(config.n_critics))
        self.target_critics = copy.deepcopy(self.critics)
        self.value = nn.Sequential(mlp(obs_dim, config.hidden), nn.Linear(config.hidden[-1], 1))
        self.actor_optim = adam(self.actor.parameters(),
                                            lr=config.actor_learning_rate)
        self.critic_optim = adam(
            [*self.critics.parameters(), *self.value.parameters()],
            lr=config.critic_learning_rate)

    def update(self, batch: Transitions, step: int, generator: torch.Generator) -> torch.Tensor:
        config = self.config
        with torch.no_grad():
            target = (batch.rewards + config.gamma * (1.0 - batch.terminals)
                      * self.value(batch.next_observations).squeeze(1))
            q_target = torch.stack([c(batch.observations, batch.actions)
                                    for c in self.target_critics]).min(dim=0).values
        q_loss = sum(torch.mean((c(batch.observations, batch.actions) - target) ** 2)
                     for c in self.critics)
        v = self.value(batch.observations).squeeze(1)
        diff = q_target - v
        v_loss = torch.mean((config.expectile - (diff < 0).float()).abs() * diff ** 2)
        critic_loss = q_loss + v_loss
        self.critic_optim.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optim.step()
        with torch.no_grad():
            advantage = q_target - self.value(batch.observations).squeeze(1)
            weight = torch.exp(config.weight_temp * advantage).clamp(max=config.max_weight)
        actor_loss = -(weight * self.actor.log_prob(batch.observations, batch.actions)).mean()
        self.actor_optim.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_optim.step()
        soft_update(self.target_critics, self.critics, config.tau)
        return critic_loss.detach()
