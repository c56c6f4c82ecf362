"""Matched start states: every behaviour's episode seeds dealt from one pool, in blocks of
alike starts (a randomised block design).

A TriFinger episode's return depends more on where the cube starts than on the behaviour:
over ten screened Push controllers, the cube's distance from the goal at reset correlates
with an episode's return at r = -0.5 to -0.9, and one behaviour's 10-episode mean moved from
252 to 576 with its seeds. Behaviours collected from seeds of their own therefore compare
their tiers on different starts; shared seeds compare them on the same ones, but the methods
then group the episodes by their seed (docs/generation.md). The block design keeps both: the
``B x n`` seeds ``first_seed, ...`` are sorted by a covariate of the start state (the
recipe's ``matched_starts``: "module:function" of ``(env, first observation) -> float``),
cut into ``n`` blocks of ``B`` neighbours, and each block deals one seed to every behaviour
in a random order. Every behaviour gets seeds of its own, and the same spread of starts.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from mbbench.errors import MbbenchError
from mbbench.generate.envs import make_env
from mbbench.tasks import Task

Covariate = Callable[[gym.Env, np.ndarray], float]


def start_covariate(name: str) -> Covariate:
    """The covariate a recipe names as "module:function"."""
    module, _, function = name.partition(":")
    try:
        return getattr(importlib.import_module(module), function)
    except (ImportError, AttributeError) as exc:
        raise MbbenchError(f"matched_starts names {name!r}, which cannot be loaded "
                           f"({exc})") from None


def start_values(task: Task, seeds: np.ndarray, covariate: Covariate) -> np.ndarray:
    """[len(seeds)] the covariate of each seed's start state (one reset per seed)."""
    env = make_env(task)
    try:
        return np.array([covariate(env, env.reset(seed=int(seed))[0]) for seed in seeds])
    finally:
        env.close()


def deal_blocks(seeds: np.ndarray, values: np.ndarray, n_behaviours: int,
                rng: np.random.Generator) -> np.ndarray:
    """[n_behaviours, n] the seeds dealt in blocks: sorted by ``values``, cut into blocks of
    ``n_behaviours`` neighbours, each block's seeds permuted across the behaviours. Row b is
    behaviour b's seeds, one from every block, easiest (lowest value) block first."""
    if seeds.size % n_behaviours:
        raise MbbenchError(f"{seeds.size} seeds do not deal into blocks of {n_behaviours}")
    blocks = seeds[np.argsort(values, kind="stable")].reshape(-1, n_behaviours)
    return rng.permuted(blocks, axis=1).T


def seed_pool(first_seed: int, n_behaviours: int, n_episodes: int) -> np.ndarray:
    """The seeds a plan deals: ``first_seed + [0, n_behaviours * n_episodes)``."""
    return first_seed + np.arange(n_behaviours * n_episodes, dtype=np.int64)


def matched_start_seeds(task: Task, covariate_name: str, first_seed: int, n_behaviours: int,
                        n_episodes: int) -> np.ndarray:
    """[n_behaviours, n_episodes] every behaviour's episode seeds under the block design,
    from :func:`seed_pool`; the same arguments give the same plan."""
    if n_behaviours < 1 or n_episodes < 1:
        raise MbbenchError(f"a start plan needs behaviours and episodes, got {n_behaviours} "
                           f"and {n_episodes}")
    seeds = seed_pool(first_seed, n_behaviours, n_episodes)
    values = start_values(task, seeds, start_covariate(covariate_name))
    rng = np.random.default_rng([first_seed, n_behaviours, n_episodes])
    return deal_blocks(seeds, values, n_behaviours, rng)
