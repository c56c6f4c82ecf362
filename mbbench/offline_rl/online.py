"""Online evaluation of a learned policy in the task's own environment.

Deterministic actions, batched over ``n_envs`` lockstep environments, on fixed episode seeds
``DOWNSTREAM_EVAL_SEED, DOWNSTREAM_EVAL_SEED + 1, ...``: disjoint from the seeds of training
evaluation, selection and collection (``tasks.py``), so no evaluation episode starts where a
dataset episode did.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mbbench.generate.rollout import Rollouts, run_episodes
from mbbench.tasks import DOWNSTREAM_EVAL_SEED, Task


def evaluate_online(task: Task, act: Callable[[np.ndarray], np.ndarray], n_episodes: int,
                    n_envs: int = 8, first_seed: int = DOWNSTREAM_EVAL_SEED) -> Rollouts:
    """``n_episodes`` episodes of the deterministic policy ``act`` (their returns, and their
    success where the env reports it: ``.summary()``)."""
    return run_episodes(task, act, first_seed=first_seed, sigma=0.0,
                        n_envs=min(n_envs, n_episodes), n_episodes=n_episodes)
