"""``pg-kmeans-refined``: a fast K-estimating method. K-means on the trajectories' TAATs with a
generous K, then the policy refinement of :mod:`mbbench.methods.blocks.refinement`, whose
Policy-Guided K-means, relative merge test and split test bring the clusters to the number of
behaviours. It skips the paper's extraction (Monte-Carlo subset search and PU filters), the
costly part of ``behaviour-aware-refined``, and is never told K."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mbbench.data import Trajectories
from mbbench.features import taat
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.blocks.kmeans import single_thread_kmeans
from mbbench.methods.blocks.refinement_config import RefinementConfig
from mbbench.methods.constraints import Interval


@dataclass
class PGKMeansRefined(RefinementConfig, ClusteringMethod):
    """TAAT k-means from a generous K, then the policy refinement; estimates K.

    Parameters
    ----------
    initial_clusters : int
        K of the first TAAT k-means, above any number of behaviours expected (the benchmark's
        datasets hold 6); the refinement merges what belongs together. The refinement's own
        hyperparameters are documented on ``RefinementConfig``.
    """

    name = "pg-kmeans-refined"

    initial_clusters: int = 12

    runtime_params: ClassVar[tuple[str, ...]] = ("diagnostics",)
    parameter_constraints: ClassVar[dict] = {
        **RefinementConfig.parameter_constraints,
        "initial_clusters": [Interval(int, 1)],
    }

    def fit_predict(self, data: Trajectories, n_clusters: int | None = None, seed: int = 0
                    ) -> np.ndarray:
        k = min(self.initial_clusters, data.n_episodes)
        first = single_thread_kmeans(taat(data), k, 10, seed)
        return self.refine(data, first, seed)
