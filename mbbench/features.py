"""Trajectory-level features: the temporal-averaged action trajectory (TAAT) and its variants.

The paper's long-horizon clustering feature (section 4.2, eq. 3) is the mean of each
trajectory's actions. Shared by the paper's method (its step 1) and the TAAT baselines.
"""

from __future__ import annotations

import numpy as np

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError

TAAT_KINDS = ("mean", "geomean", "std-l1")


def taat(data: Trajectories, kind: str = "mean", shift: float = 1.0) -> np.ndarray:
    """[E, A] one feature vector per trajectory.

    * ``mean`` (eq. 3): the arithmetic mean of the trajectory's actions.
    * ``geomean`` (appendix G, eq. 9): the per-dimension geometric mean. It is defined for
      positive values only, so each action dimension is first shifted to ``a - min + shift``
      (``min`` over the whole dataset; actions in [-1, 1] with the default ``shift = 1`` land in
      [1, 3]), the geometric mean is taken, and the shift is undone. Every shifted value is at
      least ``shift`` > 0, so the logs are finite.
    * ``std-l1``: the authors' public code's feature, the per-dimension standard deviation of
      the trajectory's L1-normalised actions (each action divided by its L1 norm).
    """
    if kind == "mean":
        return data.episode_mean(data.actions)
    if kind == "geomean":
        if shift <= 0:
            raise MbbenchError(f"geomean TAAT needs shift > 0, got {shift}")
        offset = data.actions.min(axis=0).astype(np.float64) - shift
        logs = np.log(data.actions - offset)
        return np.exp(data.episode_mean(logs)) + offset
    if kind == "std-l1":
        norms = np.abs(data.actions).sum(axis=1, keepdims=True)
        unit = data.actions / np.maximum(norms, 1e-12)
        mean = data.episode_mean(unit)
        mean_sq = data.episode_mean(unit.astype(np.float64) ** 2)
        return np.sqrt(np.maximum(mean_sq - mean**2, 0.0))
    raise MbbenchError(f"unknown TAAT kind {kind!r}; known: {', '.join(TAAT_KINDS)}")


def standardise(features: np.ndarray) -> np.ndarray:
    """Zero mean, unit variance per column; constant columns are left at zero.

    Works in place on one float64 copy: on Humanoid's 600k x 714 transitions the textbook
    ``(x - x.mean(0)) / x.std(0)`` held four full-size temporaries (14 GB) and got a benchmark
    worker killed for memory.
    """
    out = np.array(features, dtype=np.float64)  # a copy: the caller's array is not touched
    out -= out.mean(axis=0)
    std = np.sqrt(np.einsum("ij,ij->j", out, out) / max(out.shape[0], 1))
    out /= np.where(std > 0, std, 1.0)
    return out


def taat_features(data: Trajectories, kind: str = "mean", standardised: bool = False) -> np.ndarray:
    """TAAT of every trajectory, optionally standardised: the input of the TAAT baselines."""
    features = taat(data, kind)
    return standardise(features) if standardised else features
