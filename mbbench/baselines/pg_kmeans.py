"""Policy-Guided K-means (Hu, Wang and Du, "Policy-Based Trajectory Clustering in Offline
Reinforcement Learning", arXiv 2506.09202, 2025): a given-K baseline.

K-means where a centroid is a policy: every cluster fits a Gaussian behaviour-cloning policy to
its trajectories, and every trajectory then moves to the cluster whose policy gives its actions
the highest mean log-likelihood; repeat until no trajectory moves. It clusters by *how* actions
follow from states, which TAAT (one mean action per trajectory) cannot see.

Implementation choices, one setting for every dataset:

* States and actions are standardised over the dataset; each policy is an MLP mean with a
  state-independent log standard deviation per action dimension.
* The K policies are one batched network (:class:`~mbbench.methods.behaviour_aware.pu_filter.
  EnsembleMLP`), trained together: each Adam step draws ``batch_size`` transitions from every
  cluster. They are warm-started from one round to the next, as k-means keeps its centroids.
* The start is TAAT k-means (``init="taat-kmeans"``) or a uniformly random assignment.
* A cluster left empty takes the trajectories worst explained by their own cluster (the usual
  k-means repair), so K clusters always come back.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from mbbench.baselines.kmeans import kmeans_labels
from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.features import standardise, taat
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.behaviour_aware.pu_filter import EnsembleMLP
from mbbench.methods.constraints import Interval, Options

INITS = ("taat-kmeans", "random")
_LOG_2PI = math.log(2 * math.pi)


class PGKMeans(ClusteringMethod):
    """Policy-Guided K-means: one Gaussian BC policy per cluster, trajectories reassigned to the
    policy that explains their actions best; given K.

    Parameters
    ----------
    max_rounds : int
        Most fit-and-reassign rounds; it stops earlier when no trajectory moves.
    steps_per_round : int
        Adam steps of the K policies per round (warm-started across rounds).
    hidden : int
        Width of each policy's two hidden layers.
    batch_size : int
        Transitions drawn from every cluster per step.
    learning_rate : float
        Adam step size.
    init : str
        ``taat-kmeans`` (k-means on each trajectory's mean action) or ``random``.
    """

    name = "pg-kmeans"
    needs_k = True
    parameter_constraints = {
        "max_rounds": [Interval(int, 1)],
        "steps_per_round": [Interval(int, 1)],
        "hidden": [Interval(int, 1)],
        "batch_size": [Interval(int, 1)],
        "learning_rate": [Interval(float, 0, closed="neither")],
        "init": [Options(INITS)],
    }

    def __init__(self, max_rounds: int = 20, steps_per_round: int = 200, hidden: int = 64,
                 batch_size: int = 256, learning_rate: float = 1e-3,
                 init: str = "taat-kmeans"):
        self.max_rounds = max_rounds
        self.steps_per_round = steps_per_round
        self.hidden = hidden
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.init = init

    def fit_predict(self, data, n_clusters=None, seed=0):
        if n_clusters is None or n_clusters < 1:
            raise MbbenchError(f"{self.name} needs n_clusters >= 1 (given-K track)")
        self.validate_params()
        rng = np.random.default_rng(seed)
        generator = torch.Generator().manual_seed(int(rng.integers(2**62)))
        k = min(n_clusters, data.n_episodes)
        labels = self._initial(data, k, seed, rng)
        states = torch.from_numpy(standardise(data.observations).astype(np.float32))
        actions = torch.from_numpy(standardise(data.actions).astype(np.float32))
        policies = _Policies(k, states.shape[1], actions.shape[1], self.hidden, generator,
                             self.learning_rate)
        for _ in range(self.max_rounds):
            step_labels = data.broadcast(labels)
            policies.fit(states, actions, step_labels, self.steps_per_round, self.batch_size,
                         generator)
            fit = _episode_means(data, policies.log_likelihood(states, actions))
            moved = _repair_empty(np.argmax(fit, axis=1), fit, k)
            if np.array_equal(moved, labels):
                break
            labels = moved
        return labels

    def _initial(self, data: Trajectories, k: int, seed: int, rng: np.random.Generator
                 ) -> np.ndarray:
        if self.init == "random":
            return rng.integers(k, size=data.n_episodes)
        return kmeans_labels(taat(data), k, seed, n_init=10, max_fit_samples=100_000)


class _Policies:
    """K Gaussian policies with MLP means and per-dimension log stds, trained as one."""

    def __init__(self, k: int, obs_dim: int, act_dim: int, hidden: int,
                 generator: torch.Generator, learning_rate: float):
        self.mean = EnsembleMLP(k, obs_dim, hidden, 2, generator, out_dim=act_dim)
        self.log_std = torch.nn.Parameter(torch.zeros(k, 1, act_dim))
        self.optimiser = torch.optim.Adam([*self.mean.parameters(), self.log_std],
                                          lr=learning_rate)

    def _log_prob(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """[K, B] log-density of ``actions`` ([K, B, A] or [B, A]) given ``states``."""
        z = (actions - self.mean(states)) / self.log_std.exp()
        return -0.5 * (z**2 + 2 * self.log_std + _LOG_2PI).sum(-1)

    def fit(self, states: torch.Tensor, actions: torch.Tensor, step_labels: np.ndarray,
            steps: int, batch_size: int, generator: torch.Generator) -> None:
        k = self.log_std.shape[0]
        order = torch.from_numpy(np.argsort(step_labels, kind="stable"))
        counts = torch.from_numpy(np.bincount(step_labels, minlength=k))
        offsets = torch.cumsum(counts, 0) - counts
        for _ in range(steps):
            draw = (torch.rand(k, batch_size, generator=generator) * counts[:, None]).long()
            rows = order[(offsets[:, None] + draw).clamp(max=len(order) - 1)]
            loss = -self._log_prob(states[rows], actions[rows]).mean(1).sum()
            self.optimiser.zero_grad(set_to_none=True)
            loss.backward()
            self.optimiser.step()

    @torch.no_grad()
    def log_likelihood(self, states: torch.Tensor, actions: torch.Tensor,
                       chunk: int = 32_768) -> np.ndarray:
        """[N, K] log-density of every transition's action under every policy."""
        parts = [self._log_prob(states[i:i + chunk], actions[i:i + chunk]).T
                 for i in range(0, states.shape[0], chunk)]
        return torch.cat(parts).numpy().astype(np.float64)


def _episode_means(data: Trajectories, per_step: np.ndarray) -> np.ndarray:
    """[E, K] mean over each trajectory's steps of the [N, K] values."""
    return np.add.reduceat(per_step, data.episode_starts[:-1], axis=0) / (
        data.episode_lengths[:, None])


def _repair_empty(labels: np.ndarray, fit: np.ndarray, k: int) -> np.ndarray:
    """Give each empty cluster the trajectory worst explained by its own cluster."""
    labels = labels.copy()
    for empty in np.setdiff1d(np.arange(k), labels):
        own = fit[np.arange(len(labels)), labels]
        sizes = np.bincount(labels, minlength=k)
        movable = sizes[labels] > 1
        if not movable.any():
            break
        worst = np.flatnonzero(movable)[np.argmin(own[movable])]
        labels[worst] = empty
    return labels
