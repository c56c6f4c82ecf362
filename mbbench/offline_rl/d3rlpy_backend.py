"""The reference backend: d3rlpy 2.8.0 (the paper's library) with its recommended defaults.

It trains on the same episodes as the lean torch backend, so the two can be compared step for
step (``perf/bench_downstream.py``). d3rlpy is the ``downstream`` extra; 2.8.1 pins
gymnasium 1.0, which clashes with gymnasium-robotics, so the extra pins 2.8.0. Its
``get_minari`` helper pairs T+1 observations with T actions, so the ``MDPDataset`` is built
from :class:`~mbbench.data.Trajectories` directly: one observation per step, terminals =
terminations, timeouts = truncations that are not terminations.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from functools import partial

import numpy as np

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.legacy_gym import import_quietly
from mbbench.offline_rl.algorithms import get_algorithm


def _d3rlpy():
    import_quietly()  # d3rlpy imports the old gym
    try:
        import d3rlpy
        import structlog
    except ImportError:
        raise MbbenchError("backend 'd3rlpy' needs it: pip install 'mbbench[downstream]'") from None
    # d3rlpy logs every build and epoch through structlog at info level; keep warnings only.
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.WARNING))
    return d3rlpy


def mdp_dataset(data: Trajectories, rows: np.ndarray | None = None):
    """The steps ``rows`` (all when None) as a d3rlpy ``MDPDataset``. A per-transition cluster
    need not be whole episodes: wherever the next kept row is not the next step of the data,
    the segment ends there as a timeout (the MDP did not end, the data did)."""
    d3rlpy = _d3rlpy()
    rows = np.arange(data.n_transitions) if rows is None else np.asarray(rows)
    if rows.size == 0:
        raise MbbenchError("no transitions to learn from (empty set of rows)")
    terminals = data.terminations[rows]
    cut = np.append(rows[1:] != rows[:-1] + 1, True)
    timeouts = (data.truncations[rows] | cut) & ~terminals
    return d3rlpy.dataset.MDPDataset(
        observations=data.observations[rows], actions=data.actions[rows],
        rewards=data.rewards[rows], terminals=terminals.astype(np.float32),
        timeouts=timeouts.astype(np.float32),
        action_space=d3rlpy.constants.ActionSpace.CONTINUOUS)


Act = Callable[[np.ndarray], np.ndarray]


def train_d3rlpy(algorithm: str, data: Trajectories, rows: np.ndarray | None, steps: int,
                 seed: int, checkpoints: Sequence[int] = (),
                 on_checkpoint: Callable[[int, Act], None] | None = None) -> Act:
    """d3rlpy's ``algorithm`` (its default config) for ``steps`` gradient steps on ``rows``
    (all when None); returns its predict function. Training pauses at each of ``checkpoints``
    to call ``on_checkpoint(step, predict)`` (d3rlpy's ``fit`` continues where it stopped)."""
    record = get_algorithm(algorithm)
    if record.d3rlpy_config is None:
        raise MbbenchError(f"{record.label} has no d3rlpy counterpart; use --backend torch")
    d3rlpy = _d3rlpy()
    d3rlpy.seed(seed)
    algo = getattr(d3rlpy.algos, record.d3rlpy_config)().create(device="cpu:0")
    dataset = mdp_dataset(data, rows)

    # every algorithm acts by d3rlpy's predict but CRR, whose predict is stochastic
    predict: Act = (partial(_crr_mean_action, algo) if algorithm == "crr"
                    else lambda obs: algo.predict(np.asarray(obs, dtype=np.float32)))

    done = 0
    for stop in sorted({s for s in checkpoints if 0 < s < steps} | {steps}):
        algo.fit(dataset, n_steps=stop - done, n_steps_per_epoch=stop - done,
                 show_progress=False, save_interval=steps + 1,
                 logger_adapter=d3rlpy.logging.NoopAdapterFactory())
        done = stop
        if on_checkpoint is not None and stop in checkpoints:
            on_checkpoint(stop, predict)
    return predict


def _crr_mean_action(algo, obs: np.ndarray) -> np.ndarray:
    """CRR's deterministic action, tanh of its actor's mean (what the torch backend plays).
    d3rlpy 2.8's ``CRR.predict`` instead samples actions and draws one by a softmax over the
    critic (``CRRImpl.inner_predict_best_action``): stochastic, against the benchmark's
    deterministic evaluation, and on Hopper's expert data it scored 0.445 +- 0.135 against
    the torch backend's 0.785 +- 0.321. Its default config has no scalers to apply here."""
    import torch

    with torch.no_grad():
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        return algo.impl.modules.policy(x).squashed_mu.numpy()

