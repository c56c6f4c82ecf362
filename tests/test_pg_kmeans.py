"""pg-kmeans (Policy-Guided K-means): recovers behaviours by how actions follow from states."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.methods import make_method
from mbbench.methods.blocks.cluster_policies import ClusterPolicies, StepSample, repair_empty
from mbbench.metrics import adjusted_rand_index


def mirrored_behaviours(n_episodes: int = 40, length: int = 30, seed: int = 0) -> Trajectories:
    """Two behaviours with the same mean action (zero) that act on the state with opposite
    signs: a = +0.5 s or a = -0.5 s. TAAT, one mean action per trajectory, cannot tell them
    apart; a policy can."""
    rng = np.random.default_rng(seed)
    n = n_episodes * length
    labels = np.arange(n_episodes) % 2
    obs = rng.normal(size=(n, 3))
    sign = np.where(np.repeat(labels, length) == 0, 1.0, -1.0)[:, None]
    actions = 0.5 * sign * obs + 0.05 * rng.normal(size=(n, 3))
    ends = np.zeros(n, bool)
    ends[length - 1::length] = True
    return Trajectories.from_arrays(obs, actions, np.zeros(n), np.roll(obs, -1, 0),
                                    np.zeros(n, bool), ends,
                                    np.arange(0, n + 1, length), labels=labels)


def test_it_recovers_the_easy_toys_behaviours(toy):
    """From TAAT k-means (the default start); from a uniformly random start the hard
    reassignment stalls in a local optimum (ARI 0.44-0.48 on seeds 0-2), as k-means does."""
    labels = make_method("pg-kmeans").fit_predict(toy, n_clusters=6, seed=0)
    assert adjusted_rand_index(toy.labels, labels) > 0.99


def test_it_separates_behaviours_that_taat_cannot():
    data = mirrored_behaviours()
    taat = make_method("kmeans-taat").fit_predict(data, n_clusters=2, seed=0)
    policy = make_method("pg-kmeans").fit_predict(data, n_clusters=2, seed=0)
    assert adjusted_rand_index(data.labels, taat) < 0.2
    assert adjusted_rand_index(data.labels, policy) == 1.0


def test_it_is_deterministic_and_needs_k():
    data = mirrored_behaviours(seed=1)
    method = make_method("pg-kmeans", {"init": "random", "max_rounds": 2, "steps_per_round": 50})
    np.testing.assert_array_equal(method.fit_predict(data, n_clusters=2, seed=5),
                                  method.fit_predict(data, n_clusters=2, seed=5))
    with pytest.raises(MbbenchError, match="needs n_clusters"):
        method.fit_predict(data)


def test_an_empty_cluster_takes_the_worst_explained_trajectory():
    fit = np.array([[0.0, -9.0, -9.0], [-5.0, -1.0, -9.0], [-1.0, -9.0, -9.0],
                    [-2.0, -9.0, -9.0]])
    labels = repair_empty(np.array([0, 1, 0, 0]), fit, 3)
    assert labels.tolist() == [0, 1, 0, 2]  # trajectory 3 (own fit -2) was worst in cluster 0


def test_restricted_trajectory_fit_matches_the_full_one_where_allowed():
    data = mirrored_behaviours()
    sample = StepSample.of(data, 8, np.random.default_rng(0))
    generator = torch.Generator().manual_seed(0)
    policies = ClusterPolicies(3, sample, 16, generator, 1e-3)
    policies.fit(np.arange(data.n_episodes) % 3, 20, 32, generator)
    allowed = np.random.default_rng(1).random((data.n_episodes, 3)) < 0.4
    restricted = policies.trajectory_fit(allowed)
    assert np.all(np.isneginf(restricted[~allowed]))
    np.testing.assert_allclose(restricted[allowed], policies.trajectory_fit()[allowed], rtol=1e-5)
