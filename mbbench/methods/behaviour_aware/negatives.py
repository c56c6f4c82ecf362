"""Step 3a (section 5.2.1): negative samples for the PU filter, generated on the fly.

All arrays here are standardised (s, a) values. Three kinds, with shares set by the config:

* (a) **mixed**: half of them pair a seed state with an unlabelled action, half an unlabelled
  state with a seed action. "Unlabelled" is the remaining data outside the seed set; when
  nothing is outside it, kind (a) draws fall back to kind (b).
* (b) **half-random**: half pair a state drawn uniformly from the observed box (per-dimension
  min-max of the whole dataset) with a real action, half a real state with a uniform action;
  the real half comes from the seed or the unlabelled data with equal probability.
* (c) **random**: a uniform state with a uniform action.

Every draw comes from the passed ``numpy.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINDS = ("mixed", "half-random", "random")


@dataclass(frozen=True)
class Pools:
    """Row indices to draw real states and actions from, and the box of the observed space."""

    seed_rows: np.ndarray  # rows of seed-set trajectories
    unlabelled_rows: np.ndarray  # rows of the remaining trajectories outside the seed set
    low: np.ndarray  # [S + A] per-dimension minimum over the dataset (standardised)
    high: np.ndarray  # [S + A] per-dimension maximum


def sample_negatives(
    rng: np.random.Generator,
    count: int,
    states: np.ndarray,
    actions: np.ndarray,
    pools: Pools,
    shares: tuple[float, float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """[count, S + A] negative pairs and [count] kind codes (0 mixed, 1 half-random, 2 random)."""
    shares_arr = np.asarray(shares, dtype=np.float64)
    if pools.unlabelled_rows.size == 0:
        shares_arr = np.array([0.0, shares_arr[0] + shares_arr[1], shares_arr[2]])
    kinds = rng.choice(3, size=count, p=shares_arr / shares_arr.sum())
    s_dim = states.shape[1]
    low_s, high_s = pools.low[:s_dim], pools.high[:s_dim]
    low_a, high_a = pools.low[s_dim:], pools.high[s_dim:]
    # Start from uniform pairs (kind c), then overwrite halves with real values.
    out_s = rng.uniform(low_s, high_s, size=(count, s_dim)).astype(np.float32)
    out_a = rng.uniform(low_a, high_a, size=(count, actions.shape[1])).astype(np.float32)
    flip = rng.random(count) < 0.5  # which half of the pair is real / from the seed

    mixed = kinds == 0
    seed_state = mixed & flip
    seed_action = mixed & ~flip
    # (choice with size 0 from an empty pool is fine: kind (a) is off when nothing is unlabelled)
    out_s[seed_state] = states[rng.choice(pools.seed_rows, seed_state.sum())]
    out_a[seed_state] = actions[rng.choice(pools.unlabelled_rows, seed_state.sum())]
    out_s[seed_action] = states[rng.choice(pools.unlabelled_rows, seed_action.sum())]
    out_a[seed_action] = actions[rng.choice(pools.seed_rows, seed_action.sum())]

    half = kinds == 1
    real_rows = _real_rows(rng, pools, int(half.sum()))
    real_state = np.flatnonzero(half & flip)
    real_action = np.flatnonzero(half & ~flip)
    out_s[real_state] = states[real_rows[: real_state.size]]
    out_a[real_action] = actions[real_rows[real_state.size:]]
    return np.concatenate([out_s, out_a], axis=1), kinds


def _real_rows(rng: np.random.Generator, pools: Pools, count: int) -> np.ndarray:
    """Rows from the seed or the unlabelled pool with equal probability."""
    from_seed = rng.random(count) < 0.5 if pools.unlabelled_rows.size else np.ones(count, bool)
    rows = np.empty(count, dtype=np.int64)
    rows[from_seed] = rng.choice(pools.seed_rows, int(from_seed.sum()))
    if (~from_seed).any():
        rows[~from_seed] = rng.choice(pools.unlabelled_rows, int((~from_seed).sum()))
    return rows
