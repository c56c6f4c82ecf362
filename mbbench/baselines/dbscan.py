"""DBSCAN on TAAT with the paper's 400-point grid search (section 6.1).

The paper searched eps over 20 values evenly spaced in [0.1, 2] and min_samples over 1..20,
keeping the best grid point. Picking "best" by ARI needs the ground truth, which a clustering
method does not have, so the default picks the grid point with the highest internal score:

    score = silhouette(clustered points) * (share of points not labelled noise)

computed on a fixed random subsample of at most ``silhouette_samples`` points; grid points that
give fewer than 2 clusters score -1 (if none gives 2, the one with the least noise wins). The
paper's own choice is available as ``selection="oracle"``, which maximises the transition-level
ARI against the ground truth: an oracle, reported on its own marked track.

DBSCAN's noise points (label -1) are returned as one extra cluster.
The neighbourhood graph is computed once at the largest eps and reused by all 400 fits.
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import DBSCAN
from sklearn.metrics import silhouette_score
from sklearn.neighbors import NearestNeighbors

from mbbench.benchmark.metrics import adjusted_rand_index
from mbbench.errors import MbbenchError
from mbbench.features import taat_features
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.registry import register_method


def noise_as_cluster(labels: np.ndarray) -> np.ndarray:
    """Relabel DBSCAN's noise (-1) as one cluster id after the real ones."""
    labels = labels.copy()
    labels[labels < 0] = labels.max() + 1
    return labels


@register_method
class DBSCANTAAT(ClusteringMethod):
    """DBSCAN on TAAT, eps and min_samples chosen from the paper's 400-point grid."""

    name = "dbscan-taat"
    needs_k = False

    def __init__(self, eps_min: float = 0.1, eps_max: float = 2.0, n_eps: int = 20,
                 min_samples_max: int = 20, selection: str = "silhouette",
                 silhouette_samples: int = 1000, standardize: bool = False,
                 feature: str = "mean"):
        self.eps_min = eps_min  # smallest neighbourhood radius of the grid (paper: 0.1)
        self.eps_max = eps_max  # largest neighbourhood radius of the grid (paper: 2)
        self.n_eps = n_eps  # evenly spaced radii (paper: 20)
        self.min_samples_max = min_samples_max  # min_samples runs 1..this (paper: 20)
        self.selection = selection  # "silhouette" (label-free) or "oracle" (ground-truth ARI)
        self.silhouette_samples = silhouette_samples  # subsample size of the internal score
        self.standardize = standardize  # standardise TAAT before DBSCAN
        self.feature = feature  # TAAT kind

    def fit_predict(self, data, n_clusters=None, seed=0):
        if self.selection not in ("silhouette", "oracle"):
            raise MbbenchError(f"dbscan-taat: selection must be silhouette or oracle, "
                               f"got {self.selection!r}")
        if self.selection == "oracle" and not data.has_labels:
            raise MbbenchError("dbscan-taat: selection=oracle needs ground-truth labels")
        features = taat_features(data, self.feature, self.standardize)
        graph = NearestNeighbors(radius=self.eps_max).fit(features).radius_neighbors_graph(
            features, mode="distance", sort_results=True
        )
        rng = np.random.default_rng(seed)
        n = features.shape[0]
        sample = rng.choice(n, min(n, self.silhouette_samples), replace=False)
        best_score, best_labels, cache = -np.inf, np.zeros(n, dtype=np.int64), {}
        for eps in np.linspace(self.eps_min, self.eps_max, self.n_eps):
            for min_samples in range(1, self.min_samples_max + 1):
                labels = DBSCAN(eps=eps, min_samples=min_samples, metric="precomputed").fit(
                    graph
                ).labels_
                key = labels.tobytes()
                if key not in cache:
                    cache[key] = self._score(features, labels, sample, data)
                if cache[key] > best_score:
                    best_score, best_labels = cache[key], labels
        return noise_as_cluster(best_labels)

    def _score(self, features, labels, sample, data) -> float:
        if self.selection == "oracle":
            return adjusted_rand_index(data.labels, noise_as_cluster(labels),
                                       weights=data.episode_lengths)
        clustered = labels >= 0
        coverage = clustered.mean()
        sub = sample[clustered[sample]]
        if np.unique(labels[sub]).size < 2 or np.unique(labels[sub]).size >= sub.size:
            return -1.0 - (1.0 - coverage)  # no usable silhouette: prefer less noise
        return float(silhouette_score(features[sub], labels[sub])) * coverage
