"""The reference backend: d3rlpy 2.8.0 (the paper's library) with its recommended defaults.

It trains on the same episodes as the lean torch backend, so the two can be compared step for
step (``benchmarks/bench_downstream.py``). d3rlpy is the ``downstream`` extra; 2.8.1 pins
gymnasium 1.0, which clashes with gymnasium-robotics, so the extra pins 2.8.0. Its
``get_minari`` helper pairs T+1 observations with T actions, so the ``MDPDataset`` is built
from :class:`~mbbench.data.Trajectories` directly: one observation per step, terminals =
terminations, timeouts = truncations that are not terminations.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError


def _d3rlpy():
    try:
        import d3rlpy
        import structlog
    except ImportError:
        raise MbbenchError("backend 'd3rlpy' needs it: pip install 'mbbench[downstream]'") from None
    # d3rlpy logs every build and epoch through structlog at info level; keep warnings only.
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.WARNING))
    return d3rlpy


def mdp_dataset(data: Trajectories, episodes: np.ndarray | None = None):
    """The steps of ``episodes`` (all when None) as a d3rlpy ``MDPDataset``."""
    d3rlpy = _d3rlpy()
    rows = (np.arange(data.n_transitions) if episodes is None
            else data.rows_of_episodes(np.asarray(episodes)))
    terminals = data.terminations[rows]
    return d3rlpy.dataset.MDPDataset(
        observations=data.observations[rows], actions=data.actions[rows],
        rewards=data.rewards[rows], terminals=terminals.astype(np.float32),
        timeouts=(data.truncations[rows] & ~terminals).astype(np.float32),
        action_space=d3rlpy.constants.ActionSpace.CONTINUOUS)


#: The algorithms of both backends, by their short names.
ALGORITHMS = {"bc": "BCConfig", "crr": "CRRConfig", "td3bc": "TD3PlusBCConfig",
              "iql": "IQLConfig"}


def train_d3rlpy(algorithm: str, data: Trajectories, episodes: np.ndarray | None, steps: int,
                 seed: int) -> Callable[[np.ndarray], np.ndarray]:
    """d3rlpy's ``algorithm`` (its default config) for ``steps`` gradient steps on the steps of
    ``episodes``; returns its predict function."""
    if algorithm not in ALGORITHMS:
        raise MbbenchError(f"unknown algorithm {algorithm!r}; known: {', '.join(ALGORITHMS)}")
    d3rlpy = _d3rlpy()
    d3rlpy.seed(seed)
    algo = getattr(d3rlpy.algos, ALGORITHMS[algorithm])().create(device="cpu:0")
    algo.fit(mdp_dataset(data, episodes), n_steps=steps, n_steps_per_epoch=steps,
             show_progress=False, save_interval=steps + 1,
             logger_adapter=d3rlpy.logging.NoopAdapterFactory())
    return lambda obs: algo.predict(np.asarray(obs, dtype=np.float32))
