"""Contract checks every registered clustering method must pass (see mbbench.methods.base)."""

from __future__ import annotations

import numpy as np
import pytest

from mbbench.benchmark.evaluate import evaluate, validate_labels
from mbbench.data import CANONICAL_ORDER as ARRAYS
from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.methods.registry import get_method
from mbbench.metrics import adjusted_rand_index

SMALL = ToyConfig(n_behaviours=3, episodes_per_behaviour=12, min_length=20, max_length=40,
                  separation=0.5, seed=11)
EASY = ToyConfig(n_behaviours=3, episodes_per_behaviour=20, min_length=30, max_length=60,
                 separation=1.0, sigma=0.05, quality_spread=0.0, seed=12)


@pytest.fixture(scope="module")
def small():
    return _frozen(make_toy_dataset(SMALL))


def _frozen(data):
    for name in ARRAYS:
        getattr(data, name).flags.writeable = False
    return data


def _run(method_name, data, seed=0, k=None):
    method = get_method(method_name)()
    if method.needs_k and k is None:
        k = max(data.n_behaviours, 1)
    return validate_labels(method.fit_predict(data, n_clusters=k if method.needs_k else None,
                                              seed=seed), data)


def test_constructor_only_stores_hyperparameters(method_name):
    cls = get_method(method_name)
    method = cls()
    assert method.get_params() == cls.param_defaults()
    assert cls(**method.get_params()).get_params() == method.get_params()
    assert isinstance(cls.needs_k, bool) and cls.name == method_name


def test_labels_have_a_valid_shape_and_dtype(method_name, small):
    labels = _run(method_name, small)
    assert labels.shape[0] in (small.n_episodes, small.n_transitions)


def test_deterministic_under_a_seed(method_name, small):
    np.testing.assert_array_equal(_run(method_name, small, seed=3), _run(method_name, small, 3))


def test_does_not_modify_the_data(method_name, small):
    """The arrays are read-only here; a method must neither need to write them nor work around
    the flag: every array is bit-identical and still read-only after the run."""
    before = {name: getattr(small, name).copy() for name in ARRAYS}
    _run(method_name, small)
    for name in ARRAYS:
        array = getattr(small, name)
        assert not array.flags.writeable, f"{name} was made writeable"
        np.testing.assert_array_equal(array, before[name], err_msg=f"{name} was modified")


def test_default_hyperparameters_meet_the_constraints(method_name):
    cls = get_method(method_name)
    cls().validate_params()
    unknown = set(cls.parameter_constraints) - set(cls.param_defaults())
    assert not unknown, f"constraints name no hyperparameter: {sorted(unknown)}"
    assert set(cls.runtime_params) <= set(cls.param_defaults())


@pytest.mark.parametrize("n_episodes", [1, 2])
def test_tiny_datasets(method_name, small, n_episodes):
    tiny = small.select_episodes(np.arange(n_episodes))
    labels = _run(method_name, tiny, k=1 if n_episodes == 1 else None)
    assert labels.shape[0] in (tiny.n_episodes, tiny.n_transitions)


def test_one_behaviour_gives_one_dominant_cluster(method_name, small):
    one = small.select_episodes(small.labels == 0)
    labels = _run(method_name, one, k=1)
    per_step = one.broadcast(labels) if labels.shape[0] == one.n_episodes else labels
    assert np.bincount(per_step - per_step.min()).max() >= 0.5 * one.n_transitions


def test_given_k_methods_respect_n_clusters(method_name, small):
    if not get_method(method_name).needs_k:
        pytest.skip("estimates K")
    assert np.unique(_run(method_name, small, k=2)).size <= 2


def test_sensible_on_an_easy_toy_task(method_name):
    """Well-separated behaviours with little noise: any reasonable method is far above chance.

    The bar (ARI >= 0.25, chance is 0) is low on purpose: the paper's per-transition K-means
    baselines are faithful yet weak, and conformance is about sanity, not rank.
    """
    data = make_toy_dataset(EASY)
    labels = _run(method_name, data)
    step = data.broadcast(labels) if labels.shape[0] == data.n_episodes else labels
    assert adjusted_rand_index(data.step_labels(), step) >= 0.25


def test_evaluator_scores_its_output(method_name, small):
    row = evaluate(method_name, small, seed=0)
    assert row.status == "ok", row.error
    assert -1.0 <= row.ari <= 1.0 and row.k_true == small.n_behaviours
