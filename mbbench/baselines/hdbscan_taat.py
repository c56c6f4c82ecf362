"""HDBSCAN on TAAT (scikit-learn's): K from the density structure of the trajectories' mean actions.

With GMM-BIC (:mod:`.gmm_bic`), it answers whether the paper's deep method beats simple,
well-known ways to choose K.
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import HDBSCAN

from mbbench.baselines.dbscan import noise_as_cluster
from mbbench.features import taat_features
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.constraints import NONE, TAAT_CONSTRAINTS, Interval


class HDBSCANTAAT(ClusteringMethod):
    """HDBSCAN on TAAT (scikit-learn's); noise points are returned as one extra cluster.

    Parameters
    ----------
    min_cluster_share : float
        Smallest cluster, as a share of the episodes...
    min_cluster_floor : int
        ...but never fewer episodes than this.
    min_samples : int or None
        Density smoothing; None means min_cluster_size.
    standardise : bool
        Standardise TAAT first.
    feature : str
        TAAT kind (mean, geomean, std-l1).
    """

    name = "hdbscan-taat"
    needs_k = False
    parameter_constraints = {
        "min_cluster_share": [Interval(float, 0, 1, closed="right")],
        "min_cluster_floor": [Interval(int, 1)],
        "min_samples": [Interval(int, 1), NONE],
        **TAAT_CONSTRAINTS,
    }

    def __init__(self, min_cluster_share: float = 0.02, min_cluster_floor: int = 5,
                 min_samples: int | None = None, standardise: bool = False,
                 feature: str = "mean"):
        self.min_cluster_share = min_cluster_share
        self.min_cluster_floor = min_cluster_floor
        self.min_samples = min_samples
        self.standardise = standardise
        self.feature = feature

    def fit_predict(self, data, n_clusters=None, seed=0):
        features = taat_features(data, self.feature, self.standardise)
        n = features.shape[0]
        size = max(round(self.min_cluster_share * n), self.min_cluster_floor, 2)
        if n < size:  # too few episodes to form two clusters: one cluster
            return np.zeros(n, dtype=np.int64)
        model = HDBSCAN(min_cluster_size=size, min_samples=self.min_samples, copy=True)
        labels = model.fit_predict(features)
        if labels.max() < 0:  # all noise: no density structure, one cluster
            return np.zeros(n, dtype=np.int64)
        return noise_as_cluster(labels)
