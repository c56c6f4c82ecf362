"""Shared fixtures: every test gets its own empty Minari datasets root.

Each test process uses one torch thread (and its subprocesses one OpenMP thread): the suite
runs on two processes over the two cores of CI, and two threads each would oversubscribe them.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

from mbbench.data import Trajectories  # noqa: E402
from mbbench.generate.toy import ToyConfig, make_toy_dataset  # noqa: E402

torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def datasets_root(tmp_path, monkeypatch):
    root = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root


@pytest.fixture(autouse=True)
def clean_method_registry():
    """Methods a test registers do not leak into later tests."""
    from mbbench.methods.registry import isolated_registry

    with isolated_registry():
        yield


@pytest.fixture
def override_recipe(monkeypatch):
    """``override_recipe(task, preset, **changes)``: that preset's recipe, changed, for one test."""
    import dataclasses

    from mbbench import tasks

    def override(task: str, preset: str, **changes):
        original = tasks.TASKS[task]
        recipe = dataclasses.replace(original.recipes[preset], **changes)
        monkeypatch.setitem(tasks.TASKS, task, dataclasses.replace(
            original, recipes={**original.recipes, preset: recipe}))
        return recipe

    return override


@pytest.fixture(scope="session")
def toy() -> Trajectories:
    """The default toy dataset: 6 behaviours x 40 episodes."""
    return make_toy_dataset()


@pytest.fixture(scope="session")
def tiered() -> Trajectories:
    """The downstream toy (``toy-tiered``, ``catalog.TIERED_TOY``): 2 expert, 2 intermediate
    and 2 weak behaviours whose actions differ in quality, not only in kind."""
    from mbbench.catalog import TIERED_TOY

    return make_toy_dataset(TIERED_TOY)


@pytest.fixture(scope="session")
def small_toy() -> Trajectories:
    """A tiny toy dataset for IO tests."""
    return make_toy_dataset(ToyConfig(n_behaviours=3, episodes_per_behaviour=4, min_length=5,
                                      max_length=9, seed=3))


def make_arrays(lengths=(3, 2), obs_dim=2, act_dim=1, seed=0) -> dict[str, np.ndarray]:
    """Keyword arguments of a small valid Trajectories with the given episode lengths."""
    rng = np.random.default_rng(seed)
    n = sum(lengths)
    starts = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    obs = rng.standard_normal((n, obs_dim)).astype(np.float32)
    ends = np.zeros(n, dtype=bool)
    ends[starts[1:] - 1] = True
    return {
        "observations": obs,
        "actions": rng.standard_normal((n, act_dim)).astype(np.float32),
        "rewards": rng.standard_normal(n).astype(np.float32),
        "next_observations": rng.standard_normal((n, obs_dim)).astype(np.float32),
        "terminations": np.zeros(n, dtype=bool),
        "truncations": ends,
        "episode_starts": starts,
        "labels": np.arange(len(lengths), dtype=np.int64),
    }


SLOW_METHODS = ("behaviour-aware", "behaviour-aware-refined")


def pytest_collection_modifyitems(items):
    """The behaviour-aware conformance cases run its default search (z = 10^6 subsets per
    cluster, a trained ensemble per round), and behaviour-aware-refined adds its policy
    refinement: seconds each, so they belong to the slow part."""
    for item in items:
        callspec = getattr(item, "callspec", None)
        if (item.module.__name__.endswith("test_conformance_builtin") and callspec is not None
                and callspec.params.get("method") in SLOW_METHODS):
            item.add_marker(pytest.mark.slow)
