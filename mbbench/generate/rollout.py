"""Rolling a policy out in lockstep vector environments, one seed per episode.

Every episode is fully determined by its seed: the env is reset with it and the exploration
noise of the whole episode is drawn from ``numpy.random.default_rng(seed)`` when it starts. The
episodes kept are the first ones *in seed order* (``first_seed``, ``first_seed + 1``, ...) whose
lengths reach the transition budget (or count), so the result never depends on which env
finished first. Policy inference is batched over the envs; steps are recorded as whole
``[n_envs, ...]`` rows and episodes are gathered from them with one fancy index at the end.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.generate.envs import make_vector_env
from mbbench.tasks import Task

Policy = Callable[[np.ndarray], np.ndarray]

#: An episode succeeds when ``info["success"]`` holds on more than this many of its steps.
SUCCESS_STEPS = 25


@dataclass(frozen=True)
class Rollouts:
    """Whole episodes of one policy, in seed order, and the seed of each."""

    data: Trajectories
    episode_seeds: np.ndarray  # int64 [n_episodes]
    episode_success: np.ndarray | None = None  # bool [n_episodes]; None: the env has no success

    @property
    def success_rate(self) -> float | None:
        return None if self.episode_success is None else float(self.episode_success.mean())

    def summary(self) -> dict[str, float]:
        """Mean and std of the episodes' returns, and their success rate where there is one."""
        returns = self.data.episode_returns
        summary = {"return_mean": float(returns.mean()), "return_std": float(returns.std())}
        if self.success_rate is not None:
            summary["success_rate"] = self.success_rate
        return summary


class _Recorder:
    """The history of a lockstep run and the episodes that finished in it."""

    def __init__(self) -> None:
        self.steps: dict[str, list[np.ndarray]] = {k: [] for k in (
            "observations", "actions", "rewards", "next_observations", "terminations",
            "truncations")}
        self.finished: dict[int, tuple[int, int, int]] = {}  # seed -> (env, first step, length)
        self.success: list[np.ndarray] = []  # one bool row per step, where the env reports it

    def record(self, **rows: np.ndarray) -> None:
        """Copy one lockstep row of every column (floats as float32, the stored dtype)."""
        for name, row in rows.items():
            dtype = bool if name in ("terminations", "truncations") else np.float32
            self.steps[name].append(np.array(row, dtype=dtype, copy=True))

    def record_success(self, info: dict) -> None:
        if "success" in info:
            self.success.append(np.asarray(info["success"], dtype=bool)
                                & np.asarray(info.get("_success", True), dtype=bool))

    def gather(self, seeds: np.ndarray) -> Rollouts:
        env, first, length = (np.array(v, dtype=np.int64)
                              for v in zip(*(self.finished[int(s)] for s in seeds), strict=True))
        starts = np.concatenate([[0], np.cumsum(length)])
        step_index = (np.arange(starts[-1]) - np.repeat(starts[:-1], length)
                      + np.repeat(first, length))
        env_index = np.repeat(env, length)
        columns = {name: np.stack(rows)[step_index, env_index] for name, rows in self.steps.items()}
        success = None
        if self.success and len(self.success) == len(self.steps["rewards"]):
            steps = np.stack(self.success).astype(np.int64)[step_index, env_index]
            success = np.add.reduceat(steps, starts[:-1]) > SUCCESS_STEPS
        return Rollouts(Trajectories.from_arrays(**columns, episode_starts=starts), seeds,
                        success)


def run_episodes(
    task: Task,
    policy: Policy,
    *,
    first_seed: int,
    sigma: float,
    n_envs: int,
    budget_transitions: int | None = None,
    n_episodes: int | None = None,
    progress: bool = False,
    desc: str = "rollout",
) -> Rollouts:
    """Roll ``policy`` out with N(0, sigma) action noise until the kept episodes reach the budget.

    Give exactly one of ``budget_transitions`` (keep whole episodes until their total length
    reaches it) or ``n_episodes``. Actions are ``clip(policy(obs) + noise, low, high)``.
    """
    if (budget_transitions is None) == (n_episodes is None):
        raise MbbenchError("give exactly one of budget_transitions and n_episodes")
    target = budget_transitions if budget_transitions is not None else n_episodes
    if target is None or target < 1:
        raise MbbenchError(f"rollout budget must be >= 1, got {target}")
    envs = make_vector_env(task, n_envs)
    try:
        return _run(envs, policy, first_seed, sigma, budget_transitions, n_episodes,
                    tqdm(total=target, desc=desc, disable=not progress, leave=False))
    finally:
        envs.close()


def _run(envs, policy: Policy, first_seed: int, sigma: float, budget: int | None,
         n_episodes: int | None, bar) -> Rollouts:
    n_envs = envs.num_envs
    space = envs.single_action_space
    low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
    horizon = envs.envs[0].spec.max_episode_steps or 100_000
    act_dim = low.shape[0]
    seeds = first_seed + np.arange(n_envs, dtype=np.int64)
    next_seed = first_seed + n_envs
    noise = np.stack([_episode_noise(s, horizon, act_dim, sigma) for s in seeds])
    t = np.zeros(n_envs, dtype=np.int64)
    started_at = np.zeros(n_envs, dtype=np.int64)
    obs, _ = envs.reset(seed=[int(s) for s in seeds])
    recorder = _Recorder()
    kept, kept_total = first_seed, 0  # the finished prefix in seed order: [first_seed, kept)
    target = budget if budget is not None else n_episodes
    step = 0
    while True:
        action = np.clip(policy(obs) + noise[np.arange(n_envs), np.minimum(t, horizon - 1)],
                         low, high).astype(space.dtype)
        observed = np.array(obs, dtype=np.float32)  # the env reuses its buffer (copy=False)
        next_obs, reward, terminated, truncated, info = envs.step(action)
        recorder.record(observations=observed, actions=action, rewards=reward,
                        next_observations=next_obs, terminations=terminated,
                        truncations=truncated)
        recorder.record_success(info)
        t += 1
        step += 1
        done = np.flatnonzero(terminated | truncated)
        for i in done:
            recorder.finished[int(seeds[i])] = (int(i), int(started_at[i]), int(t[i]))
        while kept in recorder.finished:
            counted = recorder.finished[kept][2] if budget is not None else 1
            kept_total += counted
            bar.update(counted)
            kept += 1
            if kept_total >= target:
                bar.close()
                return recorder.gather(np.arange(first_seed, kept, dtype=np.int64))
        if done.size:
            seeds[done] = next_seed + np.arange(done.size)
            next_seed += done.size
            noise[done] = np.stack([_episode_noise(s, horizon, act_dim, sigma)
                                    for s in seeds[done]])
            t[done] = 0
            started_at[done] = step
            mask = np.zeros(n_envs, dtype=bool)
            mask[done] = True
            reset_seeds = [int(s) if m else None for s, m in zip(seeds, mask, strict=True)]
            obs, _ = envs.reset(seed=reset_seeds, options={"reset_mask": mask})
        else:
            obs = next_obs


def _episode_noise(seed: int, horizon: int, act_dim: int, sigma: float) -> np.ndarray:
    """The exploration noise of a whole episode, drawn from the episode's own seed."""
    if sigma == 0:
        return np.zeros((horizon, act_dim))
    return np.random.default_rng(seed).normal(0.0, sigma, size=(horizon, act_dim))
