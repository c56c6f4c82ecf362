"""Building a task's simulator: one place that knows about registration and build failures.

Adroit environments live in gymnasium-robotics and must be registered before ``gym.make``,
together with the project's v2-equivalent Door and Hammer (:mod:`.adroit_v2`); MuJoCo
locomotion ships with Gymnasium. Any failure to build (a missing package, a bad id, a
broken MuJoCo install) becomes one :class:`~mbbench.errors.MbbenchError` naming the task.
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from mbbench.errors import MbbenchError
from mbbench.tasks import Task

_REGISTERED_ROBOTICS = False


def register_task_envs(task: Task) -> None:
    """Make ``task.env_id`` known to ``gym.make`` / ``gym.spec`` (Adroit needs this)."""
    global _REGISTERED_ROBOTICS
    if task.domain == "toy":
        from mbbench.generate.point_mass import register_point_mass

        register_point_mass()
        return
    if task.domain != "hand" or _REGISTERED_ROBOTICS:
        return
    try:
        import gymnasium_robotics
    except ImportError as exc:
        raise MbbenchError(
            f"task {task.name!r} needs gymnasium-robotics ({exc}); pip install gymnasium-robotics"
        ) from None
    gym.register_envs(gymnasium_robotics)
    from mbbench.generate.adroit_v2 import register_v2_envs

    register_v2_envs()
    _REGISTERED_ROBOTICS = True


def make_env(task: Task) -> gym.Env:
    """One environment of ``task``, with its registered time limit."""
    register_task_envs(task)
    try:
        return gym.make(task.env_id)
    except Exception as exc:  # any build failure is reported with the task it belongs to
        raise MbbenchError(
            f"cannot build the environment {task.env_id!r} of task {task.name!r}: "
            f"{type(exc).__name__}: {exc}"
        ) from exc


def make_vector_env(task: Task, n_envs: int) -> SyncVectorEnv:
    """``n_envs`` copies stepped in lockstep; episodes are reset by the caller, with its seeds."""
    return SyncVectorEnv(
        [lambda: make_env(task) for _ in range(n_envs)],
        copy=False,
        autoreset_mode=AutoresetMode.DISABLED,
    )

