"""The toy task as a Gymnasium environment, ``mbbench/PointMass-v0``.

The toy datasets (:mod:`mbbench.generate.toy`) are rolled out with these very dynamics
(:func:`~mbbench.generate.toy.point_mass_step`), so a policy learned from toy data can be
evaluated online here: state ``[p, v]`` in R^2d, ``v' = 0.8 v + 0.2 (a - p)``,
``p' = p + 0.1 v'``, reward ``-|p'|``, terminated when ``|p|`` leaves the arena, truncated after
:data:`EVAL_HORIZON` steps (the toy's episodes last 60-140). Actions are clipped to [-1, 1].
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mbbench.generate.toy import ARENA, TOY_ENV_ID, point_mass_step

EVAL_HORIZON = 100


class PointMassEnv(gym.Env):
    """A damped point mass on a spring in ``act_dim`` dimensions."""

    metadata = {"render_modes": []}

    def __init__(self, act_dim: int = 3):
        self.act_dim = act_dim
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(act_dim,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2 * act_dim,),
                                                dtype=np.float64)
        self._pos = np.zeros(act_dim)
        self._vel = np.zeros(act_dim)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A uniform position in [-1, 1]^d at rest, or ``options={"state": [p, v]}``."""
        super().reset(seed=seed)
        state = (options or {}).get("state")
        if state is None:
            self._pos = self.np_random.uniform(-1.0, 1.0, size=self.act_dim)
            self._vel = np.zeros(self.act_dim)
        else:
            state = np.asarray(state, dtype=np.float64)
            self._pos, self._vel = state[:self.act_dim].copy(), state[self.act_dim:].copy()
        return self._obs(), {}

    def step(self, action):
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self._pos, self._vel = point_mass_step(self._pos, self._vel, action)
        reward = -float(np.linalg.norm(self._pos))
        terminated = bool(np.abs(self._pos).max() > ARENA)
        return self._obs(), reward, terminated, False, {}

    def _obs(self) -> np.ndarray:
        return np.concatenate([self._pos, self._vel])


def register_point_mass() -> None:
    """Register ``mbbench/PointMass-v0`` (idempotent)."""
    if TOY_ENV_ID not in gym.registry:
        gym.register(id=TOY_ENV_ID, entry_point=f"{__name__}:PointMassEnv",
                     max_episode_steps=EVAL_HORIZON)
