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
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.blocks.refinement_config import RefinementConfig


@dataclass
class PGKMeansRefined(RefinementConfig, ClusteringMethod):
    """TAAT k-means from a generous K (``initial_clusters``), then the policy refinement;
    estimates K. The hyperparameters are documented on ``RefinementConfig``; this method's
    fits draw half the steps per cluster of ``behaviour-aware-refined``'s.

    ``refine_batch_size`` is 128: an Adam step costs the batch times the clusters, and the
    fits are nearly all of this method's time, so half the batch takes 0.68x the time (Ant
    mixed ``-v4``), with the same K on the fresh suite (73 of 81 runs) and the board. The
    same batch cost ``behaviour-aware-refined`` two fresh runs of K and a fresh noisy run's
    ARI, so that method keeps 256 (docs/refinement.md, "Half the batch").

    ``mixture_second_cut`` is off: the second cut was measured on ``behaviour-aware-refined``
    only, on its stored extractions; this method's rows are full runs, and they keep the
    2-means cut alone until it is measured here."""

    refine_batch_size: int = 128
    mixture_second_cut: bool = False

    name = "pg-kmeans-refined"
    revision = 3  # 1: a small cluster also joins the large one far nearer it than any other;
    #               2: two small clusters far nearer each other than any larger one join;
    #               3: the fits draw 128 steps per cluster, not 256

    runtime_params: ClassVar[tuple[str, ...]] = ("diagnostics",)
    parameter_constraints: ClassVar[dict] = RefinementConfig.parameter_constraints

    def fit_predict(self, data: Trajectories, n_clusters: int | None = None, seed: int = 0
                    ) -> np.ndarray:
        return self.refine(data, self.taat_start(data, seed), seed)
