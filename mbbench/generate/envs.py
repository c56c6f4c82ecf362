"""Building a task's simulator: one place that knows about registration and build failures.

A task whose env lives outside Gymnasium's own registry names its registration hook in the
task table (``Task.register``: Adroit's in :mod:`.adroit_v2`, the toy's in
:mod:`.point_mass`); MuJoCo locomotion ships with Gymnasium. Any failure to build (a missing
package, a bad id, a broken MuJoCo install) becomes one :class:`~mbbench.errors.MbbenchError`
naming the task.
"""

from __future__ import annotations

import importlib

import gymnasium as gym
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from mbbench.errors import MbbenchError
from mbbench.tasks import Task


def register_task_envs(task: Task) -> None:
    """Make ``task.env_id`` known to ``gym.make`` / ``gym.spec`` by the task's registration
    hook; a hook whose package is missing is one clear error naming the task and the package."""
    if task.register is None:
        return
    module, _, function = task.register.partition(":")
    try:
        hook = getattr(importlib.import_module(module), function)
    except ImportError as exc:
        raise MbbenchError(f"task {task.name!r} needs a package that is not installed ({exc}); "
                           f"see the README's install section") from None
    hook()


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

