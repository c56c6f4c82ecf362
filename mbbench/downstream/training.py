"""What every training loop here shares: its seeding, and the stop on a diverging loss."""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from mbbench.downstream.networks import DeterministicActor
from mbbench.errors import MbbenchError

#: ``on_step(step, loss, actor)``, called after every gradient step (checkpoints, curves).
StepCallback = Callable[[int, float, DeterministicActor], None]


def seeded(seed: int) -> torch.Generator:
    """Seed the layers' initialisation and return the generator of every minibatch and noise
    draw, so the same seed gives the same policy."""
    torch.manual_seed(seed)
    return torch.Generator().manual_seed(seed)


def checked(loss: torch.Tensor, algorithm: str, step: int, what: str = "loss") -> float:
    """The loss as a float, or a clear error when it is NaN or infinite."""
    value = float(loss.detach())
    if not math.isfinite(value):
        raise MbbenchError(f"{algorithm} diverged: {what} {value} at gradient step {step}")
    return value
