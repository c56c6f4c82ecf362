"""What every training loop here shares: its seeding, the loop itself (draw a minibatch, take
the algorithm's gradient step, stop on a diverging loss, report, checkpoint), and the state
file that lets an interrupted policy continue from its last checkpoint."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Collection
from pathlib import Path
from typing import Any, Protocol

import torch

from mbbench.atomic import atomic_path
from mbbench.errors import MbbenchError
from mbbench.offline_rl.batches import Transitions
from mbbench.offline_rl.networks import DeterministicActor

#: ``on_step(step, loss, actor)``, called after every gradient step (checkpoints, curves).
StepCallback = Callable[[int, float, DeterministicActor], None]


def seeded(seed: int) -> torch.Generator:
    """Seed the layers' initialisation and return the generator of every minibatch and noise
    draw, so the same seed gives the same policy."""
    torch.manual_seed(seed)
    return torch.Generator().manual_seed(seed)


class Learner(Protocol):
    """One algorithm's networks, optimisers and gradient step (``bc.py``, ``crr.py``, ...),
    apart from the loop that feeds it, so a test can drive it and d3rlpy's implementation with
    the same weights and minibatches and compare them step by step."""

    # its networks and optimisers are its attributes: a resumed run restores them by name
    name: str  # for error messages: "TD3+BC diverged: critic loss nan at gradient step 7"
    loss_name: str  # what ``update`` returns: "loss" or "critic loss"
    actor: DeterministicActor  # the policy being learned (its mean, for Gaussian actors)

    def update(self, batch: Transitions, step: int, generator: torch.Generator
               ) -> torch.Tensor:
        """Gradient step ``step`` (counted from 1) on ``batch``, any noise drawn from
        ``generator``; returns the loss reported (the critic's, where there is one)."""
        ...


def train_steps(learner_class: Callable[[int, int, Any], Learner], config: Any,
                data: Transitions, steps: int, seed: int, on_step: StepCallback | None = None,
                resume: Resume | None = None) -> DeterministicActor:
    """``steps`` gradient steps of a ``learner_class(obs_dim, act_dim, config)`` seeded by
    ``seed``, on minibatches of ``config.batch_size`` transitions of ``data`` (after a resumed
    run's saved steps), ``on_step`` after each; its actor."""
    generator = seeded(seed)
    learner = learner_class(data.observations.shape[1], data.actions.shape[1], config)
    state = _state_of(learner)
    first = resume.restore(generator, state) if resume is not None else 0
    for step in range(first + 1, steps + 1):
        batch = data.sample(config.batch_size, generator)
        loss = checked(learner.update(batch, step, generator), learner.name, step,
                       learner.loss_name)
        if on_step is not None:
            on_step(step, loss, learner.actor)
        if resume is not None:
            resume.save(step, generator, state)
    return learner.actor


def _state_of(learner: Learner) -> dict[str, Any]:
    """Every network and optimiser the learner holds, by attribute name: what a resumed run
    must restore."""
    return {name: obj for name, obj in vars(learner).items()
            if isinstance(obj, torch.nn.Module | torch.optim.Optimizer)}


def checked(loss: torch.Tensor, algorithm: str, step: int, what: str = "loss") -> float:
    """The loss as a float, or a clear error when it is NaN or infinite."""
    value = float(loss.detach())
    if not math.isfinite(value):
        raise MbbenchError(f"{algorithm} diverged: {what} {value} at gradient step {step}")
    return value


class Resume:
    """A trainer's state file: every network, optimiser and the minibatch generator, written
    (atomically) after each of the steps ``at`` and read back by the next run, which continues
    from there and ends exactly where an uninterrupted run would. ``extra`` travels with it
    (the learning curve so far). Read with ``torch.load(weights_only=True)``: no pickle."""

    def __init__(self, path: str | os.PathLike, at: Collection[int]):
        self.path = Path(path)
        self.at = set(at)
        self.extra: dict[str, Any] = {}

    def restore(self, generator: torch.Generator, objects: dict[str, Any]) -> int:
        """Load the saved state into ``objects`` and ``generator``; the steps already done."""
        if not self.path.is_file():
            return 0
        state = torch.load(self.path, weights_only=True)
        for name, obj in objects.items():
            obj.load_state_dict(state["objects"][name])
        generator.set_state(state["generator"])
        self.extra.update(state["extra"])  # in place: the caller holds this dict
        return int(state["step"])

    def save(self, step: int, generator: torch.Generator, objects: dict[str, Any]) -> None:
        if step not in self.at:
            return
        state = {"step": step, "generator": generator.get_state(), "extra": self.extra,
                 "objects": {name: obj.state_dict() for name, obj in objects.items()}}
        with atomic_path(self.path, suffix=".pt") as tmp:
            torch.save(state, tmp)

    def discard(self) -> None:
        self.path.unlink(missing_ok=True)
