"""Datasets derived from a dataset's own episodes, for robustness sweeps (no new rollouts).

A derived dataset is named ``<base id>@<sweep>=<value>`` and rebuilt deterministically on
request (:func:`mbbench.catalog.load_dataset`), so every sweep point is an ordinary dataset:
``mbbench run`` evaluates it, the results store keys it by its sha256, and the id carries the
point's coordinates. The sweeps:

* ``imbalance=R``: the last two behaviours (the weak tier of a standard dataset) keep 1/R of
  the others' episodes (R = 1: equal shares, as mixed; the paper's imbalanced is about 5:1);
* ``noise=r``: the paper's state and action noise with its scale fixed at r of each dimension's
  span (the standard noisy variant draws r from 5-20%);
* ``size=n``: n random episodes per behaviour;
* ``length=L``: every episode cut into windows of L steps (shorter remainders dropped; an
  episode shorter than L is kept whole), each window an episode of its behaviour;
* ``behaviours=m``: m of the behaviours, chosen at random;
* ``transitions=N``: random episodes until N transitions (runtime scaling).
"""

from __future__ import annotations

import zlib

import numpy as np

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.generate.variants import add_noise, keep_per_label
from mbbench.tasks import MIX_SEED

#: The values of every sweep, from easy to hard (``size`` 0 / ``length`` 0 / ``transitions``
#: 0: everything).
SWEEPS: dict[str, tuple[float, ...]] = {
    "imbalance": (1, 2, 5, 10, 20, 50),
    "noise": (0.0, 0.05, 0.1, 0.2, 0.3, 0.4),
    "size": (0, 100, 50, 20, 10, 5),
    "length": (0, 200, 100, 50, 25),
    "behaviours": (6, 5, 4, 3, 2),
    "transitions": (10_000, 30_000, 100_000, 300_000, 0),
}
SEPARATOR = "@"


def point_id(base: str, sweep: str, value: float) -> str:
    """The dataset id of one sweep point."""
    check_sweep(sweep)
    return f"{base}{SEPARATOR}{sweep}={value:g}"


def parse_point(dataset_id: str) -> tuple[str, str, float] | None:
    """(base id, sweep, value) of a sweep point's id, or None for an ordinary id."""
    if SEPARATOR not in dataset_id:
        return None
    base, _, point = dataset_id.rpartition(SEPARATOR)
    sweep, sep, value = point.partition("=")
    check_sweep(sweep)
    try:
        number = float(value)
    except ValueError:
        number = None
    if not sep or number is None:
        raise MbbenchError(f"{dataset_id!r}: a sweep point is <dataset>@<sweep>=<number>")
    return base, sweep, number


def check_sweep(sweep: str) -> None:
    if sweep not in SWEEPS:
        raise MbbenchError(f"unknown sweep {sweep!r}; known: {', '.join(SWEEPS)}")


def derive(data: Trajectories, sweep: str, value: float) -> Trajectories:
    """The sweep point ``sweep=value`` of ``data`` (deterministic: one generator per sweep)."""
    check_sweep(sweep)
    if not data.has_labels:
        raise MbbenchError("a sweep needs ground-truth labels on every episode")
    rng = np.random.default_rng([MIX_SEED, zlib.crc32(sweep.encode())])
    labels = data.labels
    behaviours = np.unique(labels)
    counts = np.bincount(labels, minlength=int(behaviours.max()) + 1)
    if sweep == "imbalance":
        if value < 1:
            raise MbbenchError(f"imbalance ratio must be >= 1, got {value:g}")
        minority = behaviours[-2:] if behaviours.size > 2 else behaviours[-1:]
        keep = counts.copy()
        keep[minority] = np.maximum(1, np.floor(counts[minority] / value)).astype(np.int64)
        derived = keep_per_label(data, keep, rng)
    elif sweep == "noise":
        derived = add_noise(data, rng, (value, value)) if value > 0 else data
    elif sweep == "size":
        derived = keep_per_label(data, np.minimum(counts, int(value) or counts.max()), rng)
    elif sweep == "length":
        derived = _windows(data, int(value)) if value > 0 else data
    elif sweep == "behaviours":
        chosen = rng.choice(behaviours, size=min(int(value), behaviours.size), replace=False)
        derived = data.select_episodes(np.isin(labels, chosen))
    else:  # transitions
        derived = _first_transitions(data, int(value), rng) if value > 0 else data
    return derived.with_metadata(sweep=sweep, sweep_value=float(value))


def _windows(data: Trajectories, length: int) -> Trajectories:
    """Every episode cut into windows of ``length`` steps (see the module docstring)."""
    position = np.arange(data.n_transitions) - data.episode_starts[data.episode_index]
    episode_length = data.episode_lengths[data.episode_index]
    whole = np.minimum(episode_length // length * length, episode_length)
    short = episode_length < length
    kept = short | (position < whole)
    window_start = kept & (short & (position == 0) | ~short & (position % length == 0))
    rows = np.flatnonzero(kept)
    starts = np.concatenate([np.flatnonzero(window_start[rows]), [rows.size]])
    window_end = np.zeros(rows.size, dtype=bool)
    window_end[starts[1:] - 1] = True
    episode_of_window = data.episode_index[rows[starts[:-1]]]
    return Trajectories(
        observations=data.observations[rows], actions=data.actions[rows],
        rewards=data.rewards[rows], next_observations=data.next_observations[rows],
        terminations=data.terminations[rows],
        truncations=data.truncations[rows] | (window_end & ~data.terminations[rows]),
        episode_starts=starts.astype(np.int64), labels=data.labels[episode_of_window],
        metadata=dict(data.metadata))


def _first_transitions(data: Trajectories, budget: int, rng: np.random.Generator
                       ) -> Trajectories:
    """Whole random episodes until their lengths reach ``budget`` transitions."""
    order = rng.permutation(data.n_episodes)
    reached = np.searchsorted(np.cumsum(data.episode_lengths[order]), budget) + 1
    return data.select_episodes(np.sort(order[:reached]))
