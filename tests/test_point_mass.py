"""mbbench/PointMass-v0: the toy task online, with the dynamics its datasets were rolled out in."""

import gymnasium as gym
import numpy as np
import pytest

from mbbench.generate.envs import make_env
from mbbench.tasks import get_task


def test_the_env_replays_a_toy_episode_exactly(toy):
    data = toy
    env = make_env(get_task("toy"))
    assert env.spec.id == "mbbench/PointMass-v0" and env.spec.max_episode_steps == 100
    for episode in (0, 7):
        rows = data.rows_of_episodes(np.array([episode]))
        obs, _ = env.reset(options={"state": data.observations[rows[0]]})
        np.testing.assert_allclose(obs, data.observations[rows[0]], rtol=1e-6)
        for row in rows:
            obs, reward, terminated, truncated, _ = env.step(data.actions[row])
            np.testing.assert_allclose(obs, data.next_observations[row], rtol=1e-5, atol=1e-6)
            assert reward == pytest.approx(data.rewards[row], rel=1e-5, abs=1e-6)
            assert terminated == bool(data.terminations[row])


def test_reset_is_seeded_and_the_episode_is_truncated_at_the_horizon():
    env = make_env(get_task("toy"))
    first, _ = env.reset(seed=3)
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(first, again)
    assert np.all(np.abs(first[:3]) <= 1) and np.all(first[3:] == 0)
    steps, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(np.zeros(3, dtype=np.float32))
        assert not terminated
        steps += 1
    assert steps == 100
    assert isinstance(env.action_space, gym.spaces.Box) and env.action_space.shape == (3,)
