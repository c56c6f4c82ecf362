"""Rolling a policy out in lockstep vector environments, one seed per episode.

Every episode is fully determined by its seed: the env is reset with it and the exploration
noise of the whole episode is drawn from ``numpy.random.default_rng(seed)`` when it starts.
Episode k's seed is ``first_seed + k``, or the k-th of an explicit ``seeds`` plan (matched start
states, :mod:`.start_plan`). The episodes kept are the first ones *in that order* whose lengths
reach the transition budget (or count), so the result never depends on which env finished
first. Policy inference is batched over the envs; steps are recorded as whole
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
        #: episode index -> (env, first step, length)
        self.finished: dict[int, tuple[int, int, int]] = {}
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

    def gather(self, episodes: int, seeds: np.ndarray) -> Rollouts:
        """The first ``episodes`` episodes, whose seeds are ``seeds``."""
        env, first, length = (np.array(v, dtype=np.int64)
                              for v in zip(*(self.finished[k] for k in range(episodes)),
                                           strict=True))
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
    first_seed: int | None = None,
    seeds: np.ndarray | None = None,
    sigma: float,
    n_envs: int,
    budget_transitions: int | None = None,
    n_episodes: int | None = None,
    progress: bool = False,
    desc: str = "rollout",
) -> Rollouts:
    """Roll ``policy`` out with N(0, sigma) action noise until the kept episodes reach the budget.

    Give exactly one of ``budget_transitions`` (keep whole episodes until their total length
    reaches it) or ``n_episodes``. Episode k's seed is ``first_seed + k``, or ``seeds[k]`` where
    a plan is given (then ``n_episodes`` is its length). Actions are ``clip(policy(obs) +
    noise, low, high)``.
    """
    if (first_seed is None) == (seeds is None):
        raise MbbenchError("give exactly one of first_seed and seeds")
    if seeds is not None:
        seeds = np.asarray(seeds, dtype=np.int64)
        if budget_transitions is not None or n_episodes not in (None, seeds.size):
            raise MbbenchError(f"a plan of {seeds.size} episode seeds sets the episode count; "
                               "give no budget_transitions or n_episodes beside it")
        n_episodes = seeds.size
    if (budget_transitions is None) == (n_episodes is None):
        raise MbbenchError("give exactly one of budget_transitions and n_episodes")
    target = budget_transitions if budget_transitions is not None else n_episodes
    if target is None or target < 1:
        raise MbbenchError(f"rollout budget must be >= 1, got {target}")
    envs = make_vector_env(task, n_envs)
    try:
        seed_of = _seed_plan(first_seed, seeds)
        return _run(envs, policy, seed_of, sigma, budget_transitions, n_episodes,
                    tqdm(total=target, desc=desc, disable=not progress, leave=False))
    finally:
        envs.close()


def _seed_plan(first_seed: int | None, seeds: np.ndarray | None
               ) -> Callable[[np.ndarray], np.ndarray]:
    """Episode index -> seed. An env may start episodes past a plan's end while the kept
    prefix completes; those are never kept, so they replay the plan's seeds."""
    if seeds is None:
        return lambda index: first_seed + index
    return lambda index: seeds[index % seeds.size]


def _run(envs, policy: Policy, seed_of: Callable[[np.ndarray], np.ndarray], sigma: float,
         budget: int | None, n_episodes: int | None, bar) -> Rollouts:
    n_envs = envs.num_envs
    space = envs.single_action_space
    low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
    horizon = envs.envs[0].spec.max_episode_steps or 100_000
    act_dim = low.shape[0]
    episode = np.arange(n_envs, dtype=np.int64)  # the episode index each env runs
    seeds = seed_of(episode)
    next_episode = n_envs
    noise = np.stack([_episode_noise(s, horizon, act_dim, sigma) for s in seeds])
    t = np.zeros(n_envs, dtype=np.int64)
    started_at = np.zeros(n_envs, dtype=np.int64)
    obs, _ = envs.reset(seed=[int(s) for s in seeds])
    recorder = _Recorder()
    kept, kept_total = 0, 0  # the finished prefix in episode order: [0, kept)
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
            recorder.finished[int(episode[i])] = (int(i), int(started_at[i]), int(t[i]))
        while kept in recorder.finished:
            counted = recorder.finished[kept][2] if budget is not None else 1
            kept_total += counted
            bar.update(counted)
            kept += 1
            if kept_total >= target:
                bar.close()
                return recorder.gather(kept, seed_of(np.arange(kept, dtype=np.int64)))
        if done.size:
            episode[done] = next_episode + np.arange(done.size)
            seeds[done] = seed_of(episode[done])
            next_episode += done.size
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
