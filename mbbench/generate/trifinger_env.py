"""TriFinger Push and Lift in simulation, as seeded Gymnasium environments with flat observations.

trifinger-rl-datasets' ``SimTriFingerCubeEnv`` (the ``mbbench[trifinger]`` extra) simulates the
TriFingerPro platform of the paper's real-robot datasets. Three things keep it from being a
benchmark env as it stands, and this wrapper fixes each:

* **Seeding.** It has no ``seed()`` and ``reset(seed=...)`` raises. The goal comes from
  ``trifinger_simulation.tasks.move_cube``'s module ``RandomState`` and the cube's start pose
  from the global ``np.random``; :meth:`TriFingerCubeEnv.reset` seeds both from its seed (and
  puts the global state back), so one seed gives the same bytes every time.
* **Flat observations**, as in the real datasets: the observation dict flattened in its sorted
  key order (97 values for Push, 139 for Lift). :func:`observation_layout` names every slice.
* **Success per step** in ``info["success"]`` (cube within 2 cm of the goal; Lift also within
  22 degrees), which the rollout turns into success per episode.

Resets are the simulator's hard resets (0.15-0.22 s), never the package's 8-second evaluation
resets (``reset_fingers`` + ``reset_cube``).
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from mbbench.errors import MbbenchError

#: Gymnasium id -> (move_cube difficulty, episode length in env steps of 20 ms).
TRIFINGER_ENVS = {
    "mbbench/TriFingerPush-v0": (1, 750),  # goal position on the table
    "mbbench/TriFingerLift-v0": (4, 1500),  # goal pose in the air, orientation too
}


def _import_sim():
    try:
        from trifinger_rl_datasets.sim_env import SimTriFingerCubeEnv
        from trifinger_simulation.tasks import move_cube
    except ImportError as exc:
        raise MbbenchError(f"the TriFinger tasks need the trifinger extra ({exc}): "
                           "pip install 'mbbench[trifinger]'") from None
    return SimTriFingerCubeEnv, move_cube


@contextlib.contextmanager
def _seeded_global_numpy(seed: int) -> Iterator[None]:
    """Seed the global ``np.random`` (the simulator draws the cube's pose from it) for the
    duration of a reset, then restore whatever state the caller's code had."""
    state = np.random.get_state()  # noqa: NPY002 (the simulator's generator is the global one)
    np.random.seed(seed % 2**32)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


@dataclass(frozen=True)
class ObservationLayout:
    """Where each leaf of the simulator's observation dict sits in the flat vector."""

    slices: dict[str, slice]  # "robot_observation/position" -> slice
    size: int

    def take(self, observations: np.ndarray, key: str) -> np.ndarray:
        """The columns of ``key`` from a batch ``[..., size]`` of flat observations."""
        if key not in self.slices:
            raise MbbenchError(f"no observation key {key!r}; known: {', '.join(self.slices)}")
        return observations[..., self.slices[key]]

    @property
    def lift_task(self) -> bool:
        """Whether the goal is Lift's pose (8 keypoints) rather than Push's position."""
        return "desired_goal/object_keypoints" in self.slices


def goal_position(observations: np.ndarray, layout: ObservationLayout) -> np.ndarray:
    """[n, 3] the goal's position: Push's, or the centre of the 8 keypoints of Lift's goal
    pose."""
    if layout.lift_task:
        return layout.take(observations, "desired_goal/object_keypoints").reshape(-1, 8, 3
                                                                                  ).mean(axis=1)
    return layout.take(observations, "desired_goal/object_position")


def cube_goal_distance(env: gym.Env, observation: np.ndarray) -> float:
    """How far on the table the cube starts from the goal (the start covariate of the matched
    start plan, :mod:`mbbench.generate.start_plan`): the distance a behaviour must carry it,
    which sets most of an episode's return (docs/generation.md)."""
    layout = env.unwrapped.layout
    rows = np.asarray(observation, dtype=np.float64)[None]
    cube = layout.take(rows, "camera_observation/object_position")
    return float(np.linalg.norm((cube - goal_position(rows, layout))[0, :2]))


def observation_layout(space: gym.spaces.Dict) -> ObservationLayout:
    """The flat layout of a (nested) Dict space, in the order ``gym.spaces.flatten`` uses."""
    slices: dict[str, slice] = {}

    def walk(node: gym.Space, prefix: str, start: int) -> int:
        if isinstance(node, gym.spaces.Dict):
            for key, child in node.spaces.items():
                start = walk(child, f"{prefix}{key}/", start)
            return start
        width = gym.spaces.flatdim(node)
        slices[prefix.rstrip("/")] = slice(start, start + width)
        return start + width

    size = walk(space, "", 0)
    return ObservationLayout(slices, size)


class TriFingerCubeEnv(gym.Env):
    """The simulated cube task of one difficulty, seeded and flat (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, difficulty: int, episode_length: int) -> None:
        sim_class, self._move_cube = _import_sim()
        with warnings.catch_warnings():  # its float64 limits in float32 boxes, warned per box
            warnings.filterwarnings("ignore", message=".*precision lowered by casting")
            self.sim = sim_class(episode_length=episode_length, difficulty=difficulty,
                                 keypoint_obs=True, obs_action_delay=0, reward_type="dense",
                                 visualization=False, image_obs=False)
        self._dict_space = self.sim.observation_space
        self.layout = observation_layout(self._dict_space)
        flat = gym.spaces.flatten_space(self._dict_space)
        self.observation_space = gym.spaces.Box(flat.low.astype(np.float32),
                                                flat.high.astype(np.float32), dtype=np.float32)
        torque = self.sim.action_space
        self._low = torque.low.astype(np.float64)
        self._high = torque.high.astype(np.float64)
        self.action_space = gym.spaces.Box(self._low.astype(np.float32),
                                           self._high.astype(np.float32), dtype=np.float32)

    def _flat(self, observation: dict) -> np.ndarray:
        return gym.spaces.flatten(self._dict_space, observation).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        draw = int(self.np_random.integers(2**31)) if seed is None else int(seed)
        self._move_cube.seed(draw % 2**32)
        with _seeded_global_numpy(draw):
            observation, info = self.sim.reset()
        return self._flat(observation), {"success": False}

    def step(self, action):
        # the simulator rejects anything outside its float64 box, so float32 rounding of a
        # clipped action at the limit would raise: clip again in its own precision
        torque = np.clip(np.asarray(action, dtype=np.float64), self._low, self._high)
        observation, reward, terminated, truncated, info = self.sim.step(torque)
        return (self._flat(observation), float(reward), terminated, truncated,
                {"success": bool(info["has_achieved"])})

    def close(self) -> None:
        if getattr(self.sim, "platform", None) is not None:
            del self.sim.platform
            self.sim.platform = None


def register_trifinger_envs() -> None:
    """Make the TriFinger ids known to ``gym.make`` (idempotent); the simulator is imported only
    when an env is built, so registering works without the extra."""
    for env_id, (difficulty, length) in TRIFINGER_ENVS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=f"{__name__}:TriFingerCubeEnv",
                         max_episode_steps=length,
                         kwargs={"difficulty": difficulty, "episode_length": length})
