"""The contract every clustering method must meet, as plain functions (scikit-learn's
``check_estimator`` and ``parametrize_with_checks`` for mbbench methods).

Each check takes a method class, a registered name or an instance (whose hyperparameters every
run of the check then uses, each run on a fresh copy, as scikit-learn's ``clone``) and raises
``AssertionError`` naming what is wrong. Call them from your own tests::

    from mbbench.conformance import parametrize_with_checks

    @parametrize_with_checks([MyMethod])
    def test_my_method(method, check):
        check(method)

or all at once with :func:`check_method`, or from the shell with ``mbbench check NAME``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np

from mbbench.data import CANONICAL_ORDER as ARRAYS
from mbbench.data import Trajectories
from mbbench.evaluation.evaluate import evaluate, validate_labels
from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.registry import get_method
from mbbench.metrics import adjusted_rand_index

SMALL = ToyConfig(n_behaviours=3, episodes_per_behaviour=12, min_length=20, max_length=40,
                  separation=0.5, seed=11)
EASY = ToyConfig(n_behaviours=3, episodes_per_behaviour=20, min_length=30, max_length=60,
                 separation=1.0, sigma=0.05, quality_spread=0.0, seed=12)
#: The bar of the easy-toy check: far above chance (0), low on purpose, since the paper's
#: per-transition K-means baselines are faithful yet weak; conformance is sanity, not rank.
EASY_ARI = 0.25

MethodLike = type[ClusteringMethod] | str | ClusteringMethod
Check = Callable[[MethodLike], None]
_SMALL: list[Trajectories] = []


def _class(method: MethodLike) -> type[ClusteringMethod]:
    if isinstance(method, ClusteringMethod):
        return type(method)
    return get_method(method) if isinstance(method, str) else method


def _fresh(method: MethodLike) -> ClusteringMethod:
    """A new instance: the default one of a class or name, a copy of an instance's settings."""
    if isinstance(method, ClusteringMethod):
        return type(method)(**method.get_params())
    return _class(method)()


def _small() -> Trajectories:
    """The small toy, built once, its arrays read-only (a method must not write them)."""
    if not _SMALL:
        data = make_toy_dataset(SMALL)
        for name in ARRAYS:
            getattr(data, name).flags.writeable = False
        _SMALL.append(data)
    return _SMALL[0]


def _run(method: MethodLike, data: Trajectories, seed: int = 0,
         k: int | None = None) -> np.ndarray:
    instance = _fresh(method)
    if instance.needs_k and k is None:
        k = max(data.n_behaviours, 1)
    labels = instance.fit_predict(data, n_clusters=k if instance.needs_k else None, seed=seed)
    return validate_labels(labels, data)


def _per_step(data: Trajectories, labels: np.ndarray) -> np.ndarray:
    return data.broadcast(labels) if labels.shape[0] == data.n_episodes else labels


def check_constructor_only_stores_hyperparameters(method: MethodLike) -> None:
    cls = _class(method)
    instance = cls()
    assert instance.get_params() == cls.param_defaults(), \
        "__init__ must store each keyword argument under its own name, and nothing else"
    for given in (instance, _fresh(method)):  # the defaults, and an instance's own settings
        assert cls(**given.get_params()).get_params() == given.get_params()
    assert isinstance(cls.needs_k, bool), "needs_k must be True or False"
    if isinstance(method, str):
        assert cls.name == method, f"registered as {method!r} but named {cls.name!r}"


def check_default_hyperparameters_meet_the_constraints(method: MethodLike) -> None:
    cls = _class(method)
    cls().validate_params()
    _fresh(method).validate_params()
    unknown = set(cls.parameter_constraints) - set(cls.param_defaults())
    assert not unknown, f"constraints name no hyperparameter: {sorted(unknown)}"
    assert set(cls.runtime_params) <= set(cls.param_defaults()), \
        "runtime_params must be hyperparameters"


def check_labels_have_a_valid_shape(method: MethodLike) -> None:
    data = _small()
    labels = _run(method, data)
    assert labels.shape[0] in (data.n_episodes, data.n_transitions)


def check_deterministic_under_a_seed(method: MethodLike) -> None:
    data = _small()
    np.testing.assert_array_equal(_run(method, data, seed=3), _run(method, data, seed=3),
                                  err_msg="two runs with seed 3 gave different labels")


def check_does_not_modify_the_data(method: MethodLike) -> None:
    """The arrays are read-only here; a method must neither need to write them nor work around
    the flag: every array is bit-identical and still read-only after the run."""
    data = _small()
    before = {name: getattr(data, name).copy() for name in ARRAYS}
    _run(method, data)
    for name in ARRAYS:
        array = getattr(data, name)
        assert not array.flags.writeable, f"{name} was made writeable"
        np.testing.assert_array_equal(array, before[name], err_msg=f"{name} was modified")


def check_one_and_two_episode_datasets(method: MethodLike) -> None:
    """A dataset of one trajectory (K = 1) or two: the method returns labels, not an error
    from its library (a user's dataset can be that small; the README's example shows the
    one-line guard)."""
    data = _small()
    for n_episodes in (1, 2):
        tiny = data.select_episodes(np.arange(n_episodes))
        labels = _run(method, tiny, k=1 if n_episodes == 1 else None)
        assert labels.shape[0] in (tiny.n_episodes, tiny.n_transitions), n_episodes


def check_one_behaviour_gives_one_dominant_cluster(method: MethodLike) -> None:
    data = _small()
    one = data.select_episodes(data.labels == 0)
    per_step = _per_step(one, _run(method, one, k=1))
    assert np.bincount(per_step - per_step.min()).max() >= 0.5 * one.n_transitions, \
        "one behaviour was split with no cluster holding half of its steps"


def check_given_k_methods_respect_n_clusters(method: MethodLike) -> None:
    if not _class(method).needs_k:
        return  # it estimates K
    assert np.unique(_run(method, _small(), k=2)).size <= 2, "asked for 2 clusters"


def check_sensible_on_an_easy_toy_task(method: MethodLike) -> None:
    """Well-separated behaviours with little noise: any reasonable method is far above
    chance."""
    data = make_toy_dataset(EASY)
    ari = adjusted_rand_index(data.step_labels(), _per_step(data, _run(method, data)))
    assert ari >= EASY_ARI, f"ARI {ari:.3f} on the easy toy (at least {EASY_ARI} expected)"


def check_the_evaluator_scores_its_output(method: MethodLike) -> None:
    data = _small()
    row = evaluate(_fresh(method), data, seed=0)
    assert row.status == "ok", row.error
    assert -1.0 <= row.ari <= 1.0 and row.k_true == data.n_behaviours


CHECKS: tuple[Check, ...] = (
    check_constructor_only_stores_hyperparameters,
    check_default_hyperparameters_meet_the_constraints,
    check_labels_have_a_valid_shape,
    check_deterministic_under_a_seed,
    check_does_not_modify_the_data,
    check_one_and_two_episode_datasets,
    check_one_behaviour_gives_one_dominant_cluster,
    check_given_k_methods_respect_n_clusters,
    check_sensible_on_an_easy_toy_task,
    check_the_evaluator_scores_its_output,
)


def check_method(method: MethodLike) -> None:
    """Run every check on ``method``; the first failure raises ``AssertionError`` naming it."""
    for check in CHECKS:
        try:
            check(method)
        except AssertionError as exc:
            raise AssertionError(f"{_name(method)} fails {check.__name__}: {exc}") from exc


def method_checks(methods: Iterable[MethodLike]) -> list[tuple[MethodLike, Check]]:
    """Every (method, check) pair, for a parametrized test."""
    return [(method, check) for method in methods for check in CHECKS]


def parametrize_with_checks(methods: Sequence[MethodLike]):
    """A ``pytest.mark.parametrize`` over every (method, check) pair, ids ``name-check``; the
    test takes ``method`` and ``check`` and calls ``check(method)``."""
    import pytest

    pairs = method_checks(methods)
    return pytest.mark.parametrize(
        ("method", "check"), pairs,
        ids=[f"{_name(m)}-{c.__name__.removeprefix('check_')}" for m, c in pairs])


def _name(method: MethodLike) -> str:
    if isinstance(method, str):
        return method
    cls = _class(method)
    return cls.name or cls.__name__
