"""CRR (Wang et al., 2020), the lean torch version of d3rlpy 2.8's ``CRR``.

d3rlpy's defaults and update rule, in the order a gradient step runs them:

1. the critic (one Q-network, 256 x 256 ReLU on [s, a]) regresses on ``r + gamma (1 - d)
   Q_target(s', a')`` with ``a'`` sampled from the target actor and clipped to [-1, 1], Adam
   3e-4;
2. the actor, a Gaussian with mean ``tanh(mu(s))`` and a log-std head clamped to [-20, 2],
   maximises the ``exp(A / beta)``-weighted (beta = 1, clipped to [0, 20]) log-likelihood of
   the dataset actions, where ``A = Q(s, a) - mean_j Q(s, a_j)`` over 4 actions sampled from the
   actor and clipped to [-1, 1], Adam 3e-4;
3. every 100 steps the target critic and actor are set to the online ones ("hard" updates).

Batches of 100 transitions drawn with replacement, gamma 0.99. The evaluation policy is the
deterministic mean ``tanh(mu(s))``; d3rlpy's own ``predict`` instead resamples 4 actions by
the critic's softmax (critic-weighted policy), which is stochastic.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch

from mbbench.offline_rl.batches import Transitions
from mbbench.offline_rl.networks import Critic, GaussianActor, adam

MIN_LOGSTD, MAX_LOGSTD = -20.0, 2.0  # d3rlpy NormalPolicy's default bounds


@dataclass(frozen=True)
class CRRConfig:
    hidden: tuple[int, ...] = (256, 256)  # actor and critic layer sizes
    actor_learning_rate: float = 3e-4  # d3rlpy CRRConfig.actor_learning_rate
    critic_learning_rate: float = 3e-4  # d3rlpy CRRConfig.critic_learning_rate
    batch_size: int = 100  # transitions per gradient step
    gamma: float = 0.99  # discount
    beta: float = 1.0  # temperature of the advantage weights
    n_action_samples: int = 4  # actor samples whose mean Q is the baseline
    max_weight: float = 20.0  # the weights are clipped to [0, this]
    target_update_interval: int = 100  # hard target updates every this many steps


class CRRLearner:
    """CRR's networks, optimisers and gradient step (see :class:`~.training.Learner`)."""

    name, loss_name = "CRR", "critic loss"

    def __init__(self, obs_dim: int, act_dim: int, config: CRRConfig = CRRConfig()):
        self.config = config
        self.actor = GaussianActor(obs_dim, act_dim, config.hidden, MIN_LOGSTD, MAX_LOGSTD,
                                   std_parameter=False)
        self.critic = Critic(obs_dim, act_dim, config.hidden)
        self.target_actor = copy.deepcopy(self.actor)
        self.target_critic = copy.deepcopy(self.critic)
        self.actor_optim = adam(self.actor.parameters(),
                                            lr=config.actor_learning_rate)
        self.critic_optim = adam(self.critic.parameters(),
                                             lr=config.critic_learning_rate)

    def update(self, batch: Transitions, step: int, generator: torch.Generator) -> torch.Tensor:
        config, critic = self.config, self.critic
        with torch.no_grad():
            next_action = _sample(self.target_actor, batch.next_observations, 1, generator)[0]
            target = (batch.rewards + config.gamma * (1.0 - batch.terminals)
                      * self.target_critic(batch.next_observations, next_action))
        critic_loss = torch.mean((critic(batch.observations, batch.actions) - target) ** 2)
        self.critic_optim.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optim.step()
        with torch.no_grad():
            n, (size, obs_dim) = config.n_action_samples, batch.observations.shape
            sampled = _sample(self.actor, batch.observations, n, generator)
            repeated = batch.observations.unsqueeze(0).expand(n, -1, -1)
            baseline = critic(repeated.reshape(-1, obs_dim),
                              sampled.reshape(n * size, -1)).view(n, -1).mean(dim=0)
            advantage = critic(batch.observations, batch.actions) - baseline
            weight = torch.exp(advantage / config.beta).clamp(0.0, config.max_weight)
        actor_loss = -(weight * self.actor.log_prob(batch.observations, batch.actions)).mean()
        self.actor_optim.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_optim.step()
        if step % config.target_update_interval == 0:
            self.target_critic.load_state_dict(critic.state_dict())
            self.target_actor.load_state_dict(self.actor.state_dict())
        return critic_loss.detach()


def _sample(policy: GaussianActor, observations: torch.Tensor, n: int,
            generator: torch.Generator) -> torch.Tensor:
    """[n, B, A] actions drawn from ``policy``, clipped to the action box."""
    dist = policy.distribution(observations)
    noise = torch.randn((n, *dist.loc.shape), generator=generator)
    return (dist.loc + dist.scale * noise).clamp(-1.0, 1.0)
