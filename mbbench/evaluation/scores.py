"""Normalised downstream scores: 0 = the task's tier floor, 1 = the dataset's best behaviour.

A learned policy's return is put on the dataset's own tier scale, so 1.0 means "as good as
the best behaviour policy in the data" on every task, Humanoid included (D4RL has no reference
for it). The floor is the selection's scale 0 (the task's random reference, or the untrained
networks' return where the task measures its tiers from there) and the top is the best selected
behaviour policy's evaluated return. The toy, which has no selection, uses its behaviours'
lowest and highest mean return in the data. D4RL's normalisation (random 0, expert 1) is given
beside it where D4RL has references.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.tasks import get_task


@dataclass(frozen=True)
class TierScale:
    floor: float
    best: float
    source: str

    def normalise(self, returns: np.ndarray | float) -> np.ndarray | float:
        return (np.asarray(returns, dtype=np.float64) - self.floor) / (self.best - self.floor)


def tier_scale(data: Trajectories) -> TierScale:
    """The dataset's tier scale, from its selection record (or, for the toy, its data)."""
    meta = data.metadata
    policies = meta.get("policies") or []
    selection = meta.get("selection")
    if selection is not None and policies:
        best = max(float(p["return_mean"]) for p in policies)
        floor = float(selection["scale"]["floor"])
        source = f"floor: {selection['scale'].get('floor_source')}; 1: best behaviour policy"
    elif policies and all("mean_return" in p for p in policies):
        returns = [float(p["mean_return"]) for p in policies]
        floor, best = min(returns), max(returns)
        source = "worst and best behaviour's mean return in the data"
    else:
        raise MbbenchError(f"{meta.get('id', 'dataset')}: no behaviour-policy table to put "
                           "downstream returns on a tier scale")
    if best <= floor:
        raise MbbenchError(f"{meta.get('id', 'dataset')}: tier scale is empty "
                           f"(floor {floor:g}, best {best:g})")
    return TierScale(floor, best, source)


def curve_summary(scores: Sequence[float]) -> dict[str, float]:
    """A learning curve's final score, the mean of its last three checkpoints and its best one
    (CORL reports final and best side by side; the last-3 mean damps a curve that swings)."""
    scores = np.asarray(scores, dtype=np.float64)
    if scores.size == 0:
        raise MbbenchError("an empty learning curve has no scores")
    return {"final": float(scores[-1]), "last3": float(scores[-3:].mean()),
            "best": float(scores.max())}


def d4rl_score(task_name: str, returns: np.ndarray | float) -> np.ndarray | float | None:
    """D4RL's normalised score, or None where D4RL has no reference for the task."""
    return get_task(task_name).normalised_score(np.asarray(returns, dtype=np.float64))
