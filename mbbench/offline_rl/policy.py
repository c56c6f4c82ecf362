"""One offline policy: train an algorithm on a set of a dataset's rows, evaluate it online.

The one interface over both backends: the lean torch loops (:mod:`.bc`, :mod:`.crr`,
:mod:`.td3bc`, :mod:`.iql`) and d3rlpy itself (:mod:`.d3rlpy_backend`). Both train the same
rows with the same algorithm defaults and are evaluated by the same online protocol
(:mod:`.online`) at the same checkpoints, so a learning curve from one backend can be laid over
the other's. A diverging loss raises :class:`~mbbench.errors.MbbenchError` naming the step.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.offline_rl.algorithms import ALGORITHMS, get_algorithm
from mbbench.offline_rl.batches import Transitions
from mbbench.offline_rl.online import evaluate_online
from mbbench.offline_rl.training import Resume
from mbbench.tasks import Task

BACKENDS = ("torch", "d3rlpy")
#: A resumable policy saves its trainer state at least this often (gradient steps), so a killed
#: long run (the budget ladder's 200k steps) loses at most this much work.
SAVE_EVERY = 10_000

Act = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class TrainingSpec:
    """How every policy of a downstream run is trained and evaluated (one setting for all)."""

    algorithm: str  # bc, crr, td3bc or iql
    steps: int  # gradient steps
    eval_every: int = 0  # > 0: also evaluate every this many steps (the learning curve)
    eval_episodes: int = 20  # episodes of the final evaluation (the paper: 20)
    curve_episodes: int = 10  # episodes of each intermediate checkpoint
    backend: str = "torch"
    #: explicit checkpoints (the budget ladder's log scale) instead of every ``eval_every``;
    #: increasing, each below ``steps`` (which is always the last checkpoint)
    checkpoint_steps: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        get_algorithm(self.algorithm)  # an unknown algorithm fails here, naming the known
        if self.backend not in BACKENDS:
            raise MbbenchError(f"unknown backend {self.backend!r}; known: {', '.join(BACKENDS)}")
        for name in ("steps", "eval_episodes", "curve_episodes"):
            if getattr(self, name) < 1:
                raise MbbenchError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.eval_every < 0:
            raise MbbenchError(f"eval_every must be >= 0, got {self.eval_every}")
        explicit = list(self.checkpoint_steps)
        if explicit and (self.eval_every or explicit != sorted(set(explicit))
                         or explicit[0] < 1 or explicit[-1] >= self.steps):
            raise MbbenchError("checkpoint_steps must increase from >= 1 to below steps "
                               f"({self.steps}) and replace eval_every, got {explicit}")

    @property
    def checkpoints(self) -> list[int]:
        """Gradient steps at which the policy is evaluated, the last one included."""
        if self.checkpoint_steps:
            return [*self.checkpoint_steps, self.steps]
        every = range(self.eval_every, self.steps, self.eval_every) if self.eval_every else []
        return [*every, self.steps]

    def to_dict(self) -> dict[str, Any]:
        """The spec and the algorithm's hyperparameters: a row's training identity. A spec
        without explicit checkpoints leaves the field out, so the identities (and policy keys)
        of every row trained before the field existed stay what they were."""
        config = dataclasses.asdict(ALGORITHMS[self.algorithm].config())
        spec = dataclasses.asdict(self)
        if not self.checkpoint_steps:
            del spec["checkpoint_steps"]
        else:
            spec["checkpoint_steps"] = list(self.checkpoint_steps)
        return {**spec, "hyperparameters": config}


def train_and_evaluate(task: Task, data: Trajectories, rows: np.ndarray, spec: TrainingSpec,
                       seed: int, report: Callable[[str], None] | None = None,
                       resume_path: str | os.PathLike | None = None) -> list[dict[str, Any]]:
    """Train ``spec.algorithm`` on ``rows`` of ``data`` with ``seed``; return the learning
    curve, one ``{"step", "return_mean", "return_std"[, "success_rate"]}`` per checkpoint (the
    last is the final policy, on ``eval_episodes`` episodes). With ``resume_path`` (torch
    backend) the trainer's state is saved at every checkpoint and every :data:`SAVE_EVERY`
    steps, and a rerun continues from the last save; the file is removed when the policy is
    done."""
    torch.set_num_threads(1)
    record: dict[str, list[dict[str, Any]]] = {"curve": []}  # a resumed run restores it

    def evaluate(step: int, act: Act) -> None:
        episodes = spec.eval_episodes if step == spec.steps else spec.curve_episodes
        record["curve"].append({"step": step, **evaluate_online(task, act, episodes).summary()})
        if report is not None:
            report(f"step {step}: return {record['curve'][-1]['return_mean']:.1f}")

    if spec.backend == "d3rlpy":
        from mbbench.offline_rl.d3rlpy_backend import train_d3rlpy

        train_d3rlpy(spec.algorithm, data, rows, spec.steps, seed, spec.checkpoints, evaluate)
        return record["curve"]
    algorithm = ALGORITHMS[spec.algorithm]
    checkpoints = set(spec.checkpoints)
    resume = None
    if resume_path is not None:
        saves = checkpoints | set(range(SAVE_EVERY, spec.steps, SAVE_EVERY))
        resume = Resume(resume_path, saves - {spec.steps})
        resume.extra = record

    def on_step(step: int, loss: float, actor) -> None:
        if step in checkpoints:
            evaluate(step, actor.act)

    algorithm.train(Transitions.of_rows(data, rows), spec.steps, seed, on_step=on_step,
                    resume=resume)
    if resume is not None:
        resume.discard()
    return record["curve"]
