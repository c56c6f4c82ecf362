"""The networks of d3rlpy 2.8's default factories, shared by the torch algorithms.

* :func:`mlp`: the default vector encoder, Linear + ReLU per hidden layer (256 x 256);
* :class:`DeterministicActor`: ``DeterministicPolicy``, a linear head squashed by tanh;
* :class:`GaussianActor`: ``NormalPolicy``, mean ``tanh(mu(s))`` and a log std that is either
  one learned vector squashed into its bounds (IQL) or a linear head clamped to them (CRR);
* :class:`Critic`: ``ContinuousMeanQFunction``, an MLP on ``[s, a]``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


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


class GaussianActor(DeterministicActor):
    """d3rlpy's ``NormalPolicy``: the deterministic actor's output is the mean."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...],
                 min_logstd: float, max_logstd: float, std_parameter: bool):
        super().__init__(obs_dim, act_dim, hidden)
        self.min_logstd, self.max_logstd = min_logstd, max_logstd
        self.logstd = (nn.Parameter(torch.zeros(1, act_dim)) if std_parameter
                       else nn.Linear(hidden[-1], act_dim))

    def distribution(self, observations: torch.Tensor) -> torch.distributions.Normal:
        features = self.encoder(observations)
        mean = torch.tanh(self.head(features))
        if isinstance(self.logstd, nn.Parameter):
            logstd = (self.min_logstd
                      + torch.sigmoid(self.logstd) * (self.max_logstd - self.min_logstd))
        else:
            logstd = self.logstd(features).clamp(self.min_logstd, self.max_logstd)
        return torch.distributions.Normal(mean, logstd.exp())

    def log_prob(self, observations: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return self.distribution(observations).log_prob(actions).sum(dim=1)


class Critic(nn.Module):
    """Q(s, a): an MLP on the concatenated state and action."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.net = nn.Sequential(mlp(obs_dim + act_dim, hidden), nn.Linear(hidden[-1], 1))

    def forward(self, observations: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([observations, actions], dim=1)).squeeze(1)


def adam(parameters, lr: float) -> torch.optim.Adam:
    """d3rlpy's optimiser (Adam, its defaults), with torch's fused CPU kernel: one pass over
    all parameters instead of a Python loop over them, which is the same update to float
    rounding and 1.07-1.43x the steps per second of the plain loop on one thread
    (``perf/bench_step_throughput.py``)."""
    return torch.optim.Adam(parameters, lr=lr, fused=True)


def soft_update(target: nn.Module, online: nn.Module, tau: float) -> None:
    """target <- (1 - tau) target + tau online, parameter by parameter."""
    with torch.no_grad():
        for t, o in zip(target.parameters(), online.parameters(), strict=True):
            t.mul_(1.0 - tau).add_(o, alpha=tau)
