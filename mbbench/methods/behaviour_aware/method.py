"""The behaviour-aware deep clustering of section 5, registered as ``behaviour-aware``.

Loop (Algorithm 1): while the last cluster has not been found, extract a seed set from the
remaining trajectories (step 2), grow it with the PU filter until its membership converges
(steps 3-4), and remove it; stop at the last cluster (step 5). K is never given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.features import taat
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.behaviour_aware.config import BehaviourAwareConfig
from mbbench.methods.behaviour_aware.diagnostics import write_diagnostics
from mbbench.methods.behaviour_aware.filtering import extract_cluster
from mbbench.methods.behaviour_aware.last_cluster import is_last_cluster
from mbbench.methods.behaviour_aware.seed_set import seed_set


def standardised_pairs(data: Trajectories) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """[N, S + A] standardised (s, a) float32 and the per-dimension box (min, max) of them."""
    pairs = np.concatenate([data.observations, data.actions], axis=1)
    mean = pairs.mean(axis=0, dtype=np.float64)
    std = pairs.std(axis=0, dtype=np.float64)
    pairs = ((pairs - mean) / np.where(std > 1e-8, std, 1.0)).astype(np.float32)
    return pairs, (pairs.min(axis=0), pairs.max(axis=0))


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


@dataclass
class BehaviourAware(BehaviourAwareConfig, ClusteringMethod):
    """The paper's behaviour-aware deep clustering (TAAT seed + PU filter); estimates K.

    Its hyperparameters are those of :class:`BehaviourAwareConfig` (documented there and in
    ``mbbench methods behaviour-aware``).
    """

    name = "behaviour-aware"
    needs_k = False

    def fit_predict(self, data, n_clusters=None, seed=0):
        rng = np.random.default_rng(seed)
        generator = torch.Generator().manual_seed(int(rng.integers(2**62)))
        device = pick_device(self.device)
        features = taat(data, self.feature)
        pairs, box = standardised_pairs(data)
        total = data.n_episodes
        g2 = max(int(round(self.g2_share * total)), self.g)
        labels = np.full(total, -1, dtype=np.int64)
        remaining = np.arange(total)
        trace: list[dict] = []
        for cluster in range(self.max_clusters):
            if remaining.size <= self.g or cluster == self.max_clusters - 1:
                labels[remaining] = cluster
                trace.append({"cluster": cluster, "remaining": int(remaining.size),
                              "members": int(remaining.size), "last": True, "rounds": [],
                              "threshold": None, "lower_mode": 0, "reason": "too few left"
                              if remaining.size <= self.g else "max_clusters reached"})
                break
            local_seed = seed_set(features[remaining], rng, self.z, self.g, g2)
            result = extract_cluster(data, pairs, remaining, remaining[local_seed], box, self,
                                     rng, generator, device)
            lower = np.setdiff1d(remaining, result.members, assume_unique=True)
            last = is_last_cluster(result.threshold.value, lower.size, total,
                                   self.last_cluster_share, min_lower=self.g)
            trace.append({
                "cluster": cluster, "remaining": int(remaining.size),
                "seed": int(local_seed.size), "members": int(result.members.size),
                "threshold": result.threshold.value, "lower_mode": int(lower.size),
                "last": bool(last), "rounds": result.rounds,
                "probabilities": result.probabilities,
                "curve": (result.threshold.grid, result.threshold.density),
            })
            if last:
                labels[remaining] = cluster
                break
            labels[result.members] = cluster
            remaining = lower
        if self.diagnostics:
            write_diagnostics(self.diagnostics, trace)
        return labels

    def validate_params(self) -> None:
        """The constraint table, and the one rule that spans fields: some negatives exist."""
        super().validate_params()
        if self.mixed_share + self.half_random_share + self.random_share <= 0:
            raise MbbenchError(f"{self.name}: the negative shares (mixed_share, "
                               "half_random_share, random_share) must not all be 0")
