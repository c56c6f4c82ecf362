"""pg-kmeans-refined: TAAT k-means from a generous K, then the policy refinement, finds the
number of behaviours on its own (it is never told K)."""

from __future__ import annotations

import numpy as np
import pytest

from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.methods import get_method, make_method
from mbbench.metrics import adjusted_rand_index


@pytest.mark.slow
def test_it_recovers_the_easy_toy_from_twelve_clusters():
    toy = make_toy_dataset(ToyConfig(separation=0.6))
    labels = make_method("pg-kmeans-refined").fit_predict(toy, seed=0)
    assert np.unique(labels).size == 6
    assert adjusted_rand_index(toy.labels, labels) > 0.95


def test_it_estimates_k_and_shares_the_refinements_settings():
    cls = get_method("pg-kmeans-refined")
    assert not cls.needs_k
    refined = set(get_method("behaviour-aware-refined").param_defaults())
    own = set(cls.param_defaults())
    assert own <= refined  # every setting is the refinement's, initial_clusters included


def test_a_dataset_smaller_than_the_initial_k_is_clustered():
    toy = make_toy_dataset(ToyConfig(episodes_per_behaviour=2, n_behaviours=3))
    params = {"refine_rounds": 1, "refine_pg_rounds": 1, "refine_steps": 10,
              "refine_test_steps": 10}
    labels = make_method("pg-kmeans-refined", params).fit_predict(toy, seed=0)
    assert labels.shape == (6,) and labels.min() >= 0
