"""The v2-equivalent Adroit rewards: v1's reward with the hand-to-object term's sign fixed."""

import gymnasium as gym
import numpy as np
import pytest

from mbbench.generate.adroit_v2 import DOOR_V2, HAMMER_V2
from mbbench.generate.envs import register_task_envs
from mbbench.tasks import get_task

pytestmark = pytest.mark.slow  # MuJoCo rollouts


@pytest.mark.parametrize(("v1", "v2"), [("AdroitHandDoor-v1", DOOR_V2),
                                        ("AdroitHandHammer-v1", HAMMER_V2)])
def test_v2_reward_is_v1_minus_twice_the_hand_to_object_term(v1, v2):
    register_task_envs(get_task("door"))
    old, new = gym.make(v1), gym.make(v2)
    obs_old, _ = old.reset(seed=5)
    obs_new, _ = new.reset(seed=5)
    np.testing.assert_array_equal(obs_old, obs_new)
    actions = np.random.default_rng(0).uniform(-1, 1, (60,) + old.action_space.shape)
    for action in actions:
        obs_old, r_old, *_ = old.step(action)
        obs_new, r_new, term, trunc, info = new.step(action)
        np.testing.assert_array_equal(obs_old, obs_new)  # same dynamics and observations
        distance = new.unwrapped.hand_to_object()
        # v1 pays +0.1 d, upstream v2 -0.1 d; every other term is shared.
        assert r_new == pytest.approx(r_old - 0.2 * distance, abs=1e-12)
        assert distance > 0 and not term and "success" in info
    assert new.spec.max_episode_steps == 200


def test_door_distance_is_the_palm_to_handle_observation():
    """Door's observation 35:38 is the palm-to-handle vector: its norm is the corrected term."""
    register_task_envs(get_task("door"))
    env = gym.make(DOOR_V2)
    env.reset(seed=1)
    obs, *_ = env.step(env.action_space.sample())
    assert np.linalg.norm(obs[35:38]) == pytest.approx(env.unwrapped.hand_to_object(), rel=1e-6)
