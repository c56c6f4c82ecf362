"""Adroit Door and Hammer with upstream v2's corrected dense reward, for gymnasium-robotics 1.4.2.

In ``AdroitHand{Door,Hammer}-v1`` the dense reward's hand-to-object term has the wrong sign: it
pays ``+0.1 * ||palm - handle||`` (Door) or ``+0.1 * ||palm - hammer||`` (Hammer), i.e. for
moving the hand *away* from the object. Upstream fixed it (Farama-Foundation/Gymnasium-Robotics
PR #220) and registered the fixed envs as ``AdroitHand*-v2`` (PR #306), in releases after 1.4.2,
the newest installable here. v2 differs from v1 in that one term only, so these subclasses keep
v1's dynamics, observations and every other reward term and replace ``+0.1 d`` by ``-0.1 d``:
``reward_v2 = reward_v1 - 0.2 d``, with ``d`` measured after the step exactly as v1 does (equal to
v2's reward up to float rounding, ~1e-15). The sparse variants are unchanged upstream and
not wrapped.

They are registered as ``mbbench/AdroitHandDoor-v2`` and ``mbbench/AdroitHandHammer-v2``. Once a
gymnasium-robotics with v2 can be installed, set the task's ``env_id`` in ``tasks.py`` to the
upstream ``AdroitHandDoor-v2`` / ``AdroitHandHammer-v2``: the rewards agree, so the zoo's
policies carry over, but the datasets' bytes may differ in the last bits and get a new version.
"""

from __future__ import annotations

import gymnasium as gym
import gymnasium_robotics
import numpy as np
from gymnasium_robotics.envs.adroit_hand.adroit_door import AdroitHandDoorEnv
from gymnasium_robotics.envs.adroit_hand.adroit_hammer import AdroitHandHammerEnv

#: Weight of the hand-to-object distance in the dense reward (v1: +0.1, v2: -0.1).
HAND_TO_OBJECT_WEIGHT = 0.1
DOOR_V2 = "mbbench/AdroitHandDoor-v2"
HAMMER_V2 = "mbbench/AdroitHandHammer-v2"


class _CorrectedHandToObject:
    """v2's dense reward on a v1 env: v1 pays +0.1 d, v2 -0.1 d, so subtract 0.2 d."""

    def step(self, a):
        obs, reward, terminated, truncated, info = super().step(a)
        if not self.sparse_reward:
            reward -= 2 * HAND_TO_OBJECT_WEIGHT * self.hand_to_object()
        return obs, reward, terminated, truncated, info


class AdroitHandDoorV2(_CorrectedHandToObject, AdroitHandDoorEnv):
    """``AdroitHandDoor-v1`` with v2's reward: ``-0.1 * ||palm - handle||``."""

    def hand_to_object(self) -> float:
        palm = self.data.site_xpos[self.grasp_site_id].ravel()
        handle = self.data.site_xpos[self.handle_site_id].ravel()
        return float(np.linalg.norm(palm - handle))


class AdroitHandHammerV2(_CorrectedHandToObject, AdroitHandHammerEnv):
    """``AdroitHandHammer-v1`` with v2's reward: ``-0.1 * ||palm - hammer||``."""

    def hand_to_object(self) -> float:
        palm = self.data.site_xpos[self.S_grasp_site_id].ravel()
        hammer = self.data.xpos[self.obj_body_id].ravel()
        return float(np.linalg.norm(palm - hammer))


def register_adroit_envs() -> None:
    """Register gymnasium-robotics' Adroit envs and both v2 ids (with v1's episode length,
    200 steps); idempotent. The Adroit tasks' registration hook (``Task.register``)."""
    if "AdroitHandPen-v1" not in gym.registry:
        gym.register_envs(gymnasium_robotics)
    for env_id, cls in ((DOOR_V2, AdroitHandDoorV2), (HAMMER_V2, AdroitHandHammerV2)):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=f"{__name__}:{cls.__name__}",
                         max_episode_steps=200)
