"""Policy-Guided K-means (Hu, Wang and Du, "Policy-Based Trajectory Clustering in Offline
Reinforcement Learning", arXiv 2506.09202, 2025): a given-K baseline.

K-means where a centroid is a policy: every cluster fits a Gaussian behaviour-cloning policy to
its trajectories, and every trajectory then moves to the cluster whose policy gives its actions
the highest mean log-likelihood; repeat until no trajectory moves. It clusters by *how* actions
follow from states, which TAAT (one mean action per trajectory) cannot see.

Implementation choices, one setting for every dataset:

* The policies (:mod:`mbbench.methods.blocks.cluster_policies`) are one batched network, trained on
  every step of their trajectories: each Adam step draws ``batch_size`` transitions from every
  cluster. They are warm-started from one round to the next, as k-means keeps its centroids.
* The start is TAAT k-means (``init="taat-kmeans"``) or a uniformly random assignment.
* A cluster left empty takes the trajectories worst explained by their own cluster (the usual
  k-means repair), so K clusters always come back.
"""

from __future__ import annotations

import numpy as np
import torch

from mbbench.baselines.kmeans import kmeans_labels
from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.features import taat
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.blocks.cluster_policies import ClusterPolicies, StepSample, repair_empty
from mbbench.methods.constraints import Interval, Options

INITS = ("taat-kmeans", "random")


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
        rng = np.random.default_rng(seed)
        generator = torch.Generator().manual_seed(int(rng.integers(2**62)))
        k = min(n_clusters, data.n_episodes)
        labels = self._initial(data, k, seed, rng)
        policies = ClusterPolicies(k, StepSample.of(data, 0, rng), self.hidden, generator,
                                   self.learning_rate)
        for _ in range(self.max_rounds):
            policies.fit(labels, self.steps_per_round, self.batch_size, generator)
            fit = policies.trajectory_fit()
            moved = repair_empty(np.argmax(fit, axis=1), fit, k)
            if np.array_equal(moved, labels):
                break
            labels = moved
        return labels

    def _initial(self, data: Trajectories, k: int, seed: int, rng: np.random.Generator
                 ) -> np.ndarray:
        if self.init == "random":
            return rng.integers(k, size=data.n_episodes)
        return kmeans_labels(taat(data), k, seed, n_init=10, max_fit_samples=100_000)
