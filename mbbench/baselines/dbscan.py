"""DBSCAN on TAAT with the paper's 400-point grid search (section 6.1).

The paper searched eps over 20 values evenly spaced in [0.1, 2] and min_samples over 1..20,
keeping the best grid point. Picking "best" by ARI needs the ground truth, which a clustering
method does not have, so the default picks the grid point with the highest internal score:

    score = silhouette(clustered points) * (share of points not labelled noise)

computed on a fixed random subsample of at most ``silhouette_samples`` points; grid points that
give fewer than 2 clusters score -1 (if none gives 2, the one with the least noise wins). The
paper's own choice is available as ``selection="oracle"``, which maximises the transition-level
ARI against the ground truth: an oracle, reported on its own marked track. The ground truth
reaches it only through ``fit_predict``'s explicit ``ground_truth`` argument, which the evaluator
passes because :attr:`uses_ground_truth` says so; the method never reads the dataset's labels.

DBSCAN's noise points (label -1) are returned as one extra cluster.
The neighbourhood graph is computed once at the largest eps and reused by all 400 fits. A grid
point where every point is a core point (at least min_samples neighbours within eps, itself
included, as DBSCAN counts) and the eps-graph is one connected component gives one cluster with
no noise, exactly what DBSCAN would return; it is not fitted. On Humanoid, whose 6,769 TAATs are
almost all within eps = 2 of each other, those fits were nearly all of the run's 20 minutes.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components
from sklearn.cluster import DBSCAN
from sklearn.metrics import silhouette_score
from sklearn.neighbors import NearestNeighbors

from mbbench.errors import MbbenchError
from mbbench.features import taat_features
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.constraints import TAAT_CONSTRAINTS, Interval, Options
from mbbench.metrics import adjusted_rand_index


def noise_as_cluster(labels: np.ndarray) -> np.ndarray:
    """Relabel DBSCAN's noise (-1) as one cluster id after the real ones."""
    labels = labels.copy()
    labels[labels < 0] = labels.max() + 1
    return labels


class DBSCANTAAT(ClusteringMethod):
    """DBSCAN on TAAT, eps and min_samples chosen from the paper's 400-point grid.

    Parameters
    ----------
    eps_min, eps_max : float
        Smallest and largest neighbourhood radius of the grid (paper: 0.1 and 2).
    n_eps : int
        Evenly spaced radii (paper: 20).
    min_samples_max : int
        min_samples runs 1..this (paper: 20).
    selection : str
        "silhouette" (label-free, the default) or "oracle" (the paper's: the grid point with
        the best ARI against ``ground_truth``; the oracle track).
    silhouette_samples : int
        Subsample size of the internal score.
    standardise : bool
        Standardise TAAT before DBSCAN.
    feature : str
        TAAT kind (mean, geomean, std-l1).
    """

    name = "dbscan-taat"
    needs_k = False
    parameter_constraints = {
        "eps_min": [Interval(float, 0, closed="neither")],
        "eps_max": [Interval(float, 0, closed="neither")],
        "n_eps": [Interval(int, 1)],
        "min_samples_max": [Interval(int, 1)],
        "selection": [Options(("silhouette", "oracle"))],
        "silhouette_samples": [Interval(int, 2)],
        **TAAT_CONSTRAINTS,
    }

    def __init__(self, eps_min: float = 0.1, eps_max: float = 2.0, n_eps: int = 20,
                 min_samples_max: int = 20, selection: str = "silhouette",
                 silhouette_samples: int = 1000, standardise: bool = False,
                 feature: str = "mean"):
        self.eps_min = eps_min
        self.eps_max = eps_max
        self.n_eps = n_eps
        self.min_samples_max = min_samples_max
        self.selection = selection
        self.silhouette_samples = silhouette_samples
        self.standardise = standardise
        self.feature = feature

    @property
    def uses_ground_truth(self) -> bool:
        return self.selection == "oracle"

    def fit_predict(self, data, n_clusters=None, seed=0, ground_truth=None):
        if self.uses_ground_truth and ground_truth is None:
            raise MbbenchError("dbscan-taat: selection=oracle needs ground_truth= (the "
                               "per-episode true labels; the evaluator passes them)")
        features = taat_features(data, self.feature, self.standardise)
        graph = NearestNeighbors(radius=self.eps_max).fit(features).radius_neighbors_graph(
            features, mode="distance", sort_results=True
        )
        rng = np.random.default_rng(seed)
        n = features.shape[0]
        sample = rng.choice(n, min(n, self.silhouette_samples), replace=False)
        best_score, best_labels, cache = -np.inf, np.zeros(n, dtype=np.int64), {}
        with_self = _with_diagonal(graph)
        for eps in np.linspace(self.eps_min, self.eps_max, self.n_eps):
            neighbours, connected = _reach(with_self, eps)
            for min_samples in range(1, self.min_samples_max + 1):
                if connected and neighbours.min() >= min_samples:
                    labels = np.zeros(n, dtype=np.intp)  # all core, one component
                else:
                    labels = DBSCAN(eps=eps, min_samples=min_samples,
                                    metric="precomputed").fit(graph).labels_
                key = labels.tobytes()
                if key not in cache:
                    cache[key] = self._score(features, labels, sample, data, ground_truth)
                if cache[key] > best_score:
                    best_score, best_labels = cache[key], labels
        return noise_as_cluster(best_labels)

    def _score(self, features, labels, sample, data, ground_truth) -> float:
        if self.uses_ground_truth:
            return adjusted_rand_index(ground_truth, noise_as_cluster(labels),
                                       weights=data.episode_lengths)
        clustered = labels >= 0
        coverage = clustered.mean()
        sub = sample[clustered[sample]]
        if np.unique(labels[sub]).size < 2 or np.unique(labels[sub]).size >= sub.size:
            return -1.0 - (1.0 - coverage)  # no usable silhouette: prefer less noise
        return float(silhouette_score(features[sub], labels[sub])) * coverage


def _with_diagonal(graph: sparse.csr_matrix) -> sparse.csr_matrix:
    """The radius graph with every point its own neighbour, as DBSCAN makes it before fitting."""
    graph = graph.copy()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sparse.SparseEfficiencyWarning)
        graph.setdiag(graph.diagonal())
    return graph.tocsr()


def _reach(graph: sparse.csr_matrix, eps: float) -> tuple[np.ndarray, bool]:
    """Each point's neighbours within ``eps`` (itself included) and whether the eps-graph is
    one connected component."""
    within = graph.data <= eps
    neighbours = np.add.reduceat(within.astype(np.int64), graph.indptr[:-1])
    sub = sparse.csr_matrix((graph.data[within], graph.indices[within],
                             np.concatenate([[0], np.cumsum(neighbours)])), shape=graph.shape)
    n_components, _ = connected_components(sub, directed=False)
    return neighbours, n_components == 1
