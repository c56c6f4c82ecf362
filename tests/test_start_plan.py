"""Matched start states: seeds dealt to behaviours in blocks of alike starts, and rollouts that
follow such a plan."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from mbbench.errors import MbbenchError
from mbbench.generate.rollout import run_episodes
from mbbench.generate.start_plan import deal_blocks, matched_start_seeds
from mbbench.tasks import Recipe, Task


class _StartAtSeed(gym.Env):
    """Ten-step episodes whose start value is the reset seed, and whose reward is 1 a step
    from the step ``seed % 7`` on: an episode's return tells its seed apart."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.start = 0, int(seed)
        return np.array([self.start], np.float32), {}

    def step(self, action):
        self.t += 1
        return (np.array([self.start], np.float32), float(self.t > self.start % 7), False,
                False, {})


def start_value(env: gym.Env, observation: np.ndarray) -> float:
    """The covariate of these tests: the start's value, read from the env (not the
    observation), as a task's covariate may."""
    return float(env.unwrapped.start)


@pytest.fixture(scope="module")
def task() -> Task:
    if "mbbench-test/StartAtSeed-v0" not in gym.registry:
        gym.register("mbbench-test/StartAtSeed-v0", entry_point=_StartAtSeed,
                     max_episode_steps=10)
    return Task("start", "mbbench-test/StartAtSeed-v0", "locomotion", None, None, "test")


def test_each_behaviour_gets_one_seed_of_every_block_of_alike_starts():
    seeds = np.arange(100, 112)
    values = np.array([5, 1, 9, 3, 11, 0, 7, 2, 10, 4, 8, 6])  # seed 105 starts easiest
    plan = deal_blocks(seeds, values, 3, np.random.default_rng(0))
    assert plan.shape == (3, 4)
    assert sorted(plan.ravel()) == seeds.tolist()  # every seed once: no shared starts
    rank = np.argsort(np.argsort(values))[plan - 100]  # each seed's place in the start order
    np.testing.assert_array_equal(rank // 3, np.tile(np.arange(4), (3, 1)))
    orders = {tuple(plan[:, j]) for j in range(4)}
    assert len(orders) > 1  # blocks are dealt in a random order, not by rank
    with pytest.raises(MbbenchError, match="blocks of 5"):
        deal_blocks(seeds, values, 5, np.random.default_rng(0))


def test_the_plan_is_made_from_the_envs_starts_and_repeats(task):
    name = f"{__name__}:start_value"
    plan = matched_start_seeds(task, name, 40, n_behaviours=3, n_episodes=4)
    assert sorted(plan.ravel()) == list(range(40, 52))
    np.testing.assert_array_equal(np.sort(plan, axis=0),
                                  (40 + np.arange(12)).reshape(4, 3).T)  # blocks of 3 by start
    np.testing.assert_array_equal(plan, matched_start_seeds(task, name, 40, 3, 4))
    with pytest.raises(MbbenchError, match="cannot be loaded"):
        matched_start_seeds(task, f"{__name__}:no_such_covariate", 40, 3, 4)


def test_rollouts_follow_a_seed_plan_episode_for_episode(task):
    """A plan's episodes are the seeds' own episodes in the plan's order, whatever the number
    of envs (which start episodes past the plan's end while its last ones finish)."""
    policy = lambda obs: np.zeros((len(obs), 1))  # noqa: E731
    plan = np.array([17, 3, 12, 5, 9])
    for n_envs in (1, 3):
        out = run_episodes(task, policy, seeds=plan, sigma=0.1, n_envs=n_envs)
        np.testing.assert_array_equal(out.episode_seeds, plan)
        np.testing.assert_array_equal(out.data.observations[out.data.episode_starts[:-1], 0], plan)
        for k, seed in enumerate(plan):
            alone = run_episodes(task, policy, first_seed=int(seed), sigma=0.1, n_envs=1,
                                 n_episodes=1).data
            episode = out.data.select_episodes(np.arange(plan.size) == k)
            assert episode.sha256() == alone.sha256()
    with pytest.raises(MbbenchError, match="sets the episode count"):
        run_episodes(task, policy, seeds=plan, sigma=0.1, n_envs=1, n_episodes=3)
    with pytest.raises(MbbenchError, match="first_seed and seeds"):
        run_episodes(task, policy, first_seed=0, seeds=plan, sigma=0.1, n_envs=1)


def test_a_matched_recipe_must_say_how_many_episodes_it_deals():
    with pytest.raises(MbbenchError, match="episodes_per_policy"):
        Recipe("scripted", 0, 0, 0, 0, 25_000, 0.02, matched_starts=f"{__name__}:start_value")
