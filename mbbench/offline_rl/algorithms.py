"""One record per offline-RL algorithm: every consumer (the trainer, the d3rlpy backend, the
CLI, the board, the parity test) reads this table, so adding an algorithm is its learner module
plus one entry here (and, where the paper published it, its Table 7 row in
:mod:`mbbench.paper_numbers`).

Learners and configs are named as ``module:Class`` and imported on first use, as the method
registry does, so the table (and the CLI's help, which lists it) imports no torch.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from mbbench import paper_numbers
from mbbench.errors import MbbenchError

if TYPE_CHECKING:
    from mbbench.offline_rl.batches import Transitions
    from mbbench.offline_rl.networks import DeterministicActor
    from mbbench.offline_rl.training import Resume, StepCallback


@dataclass(frozen=True)
class Algorithm:
    """An offline-RL algorithm as the benchmark knows it."""

    name: str  # short name in training specs, result rows and the CLI ("td3bc")
    label: str  # how the board writes it ("TD3+BC")
    learner_ref: str  # "module:Class" of the lean torch learner (d3rlpy's update rule)
    config_ref: str  # "module:Class" of its hyperparameters, d3rlpy's defaults
    d3rlpy_config: str | None = None  # d3rlpy.algos config class (None: no reference backend)

    @property
    def learner(self) -> type:
        """The learner class (a :class:`~mbbench.offline_rl.training.Learner`)."""
        return _load(self.learner_ref)

    @property
    def config(self) -> type:
        """The config dataclass; ``config()`` is the algorithm's default setting."""
        return _load(self.config_ref)

    @property
    def paper_table7(self) -> tuple[float, float] | None:
        """The paper's Table 7 average (Uni*, Multi), where it published one."""
        return paper_numbers.TABLE7.get(self.name)

    def train(self, data: Transitions, steps: int, seed: int, config: Any = None,
              on_step: StepCallback | None = None, resume: Resume | None = None
              ) -> DeterministicActor:
        """``steps`` gradient steps (``config`` defaults to the algorithm's), ``on_step(step,
        loss, actor)`` after each; the learned actor. A NaN or infinite loss raises
        :class:`~mbbench.errors.MbbenchError` naming the step."""
        from mbbench.offline_rl.training import train_steps

        return train_steps(self.learner, config if config is not None else self.config(), data,
                           steps, seed, on_step, resume)


def _load(reference: str) -> type:
    module, _, name = reference.partition(":")
    return getattr(importlib.import_module(module), name)


ALGORITHMS: dict[str, Algorithm] = {a.name: a for a in (
    Algorithm("bc", "BC", "mbbench.offline_rl.bc:BCLearner", "mbbench.offline_rl.bc:BCConfig",
              "BCConfig"),
    Algorithm("crr", "CRR", "mbbench.offline_rl.crr:CRRLearner",
              "mbbench.offline_rl.crr:CRRConfig", "CRRConfig"),
    Algorithm("td3bc", "TD3+BC", "mbbench.offline_rl.td3bc:TD3BCLearner",
              "mbbench.offline_rl.td3bc:TD3BCConfig", "TD3PlusBCConfig"),
    Algorithm("iql", "IQL", "mbbench.offline_rl.iql:IQLLearner",
              "mbbench.offline_rl.iql:IQLConfig", "IQLConfig"),
)}


def get_algorithm(name: str) -> Algorithm:
    """The record of ``name``, or a clear error listing the known ones."""
    if name not in ALGORITHMS:
        raise MbbenchError(f"unknown algorithm {name!r}; known: {', '.join(ALGORITHMS)}")
    return ALGORITHMS[name]
