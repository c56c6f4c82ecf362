"""The paper's three K-means baselines (section 6.1); all are told the true K.

K-means on millions of rows stays fast by fitting on a random subsample of at most
``max_fit_samples`` rows (``n_init`` restarts) and then assigning every row to its nearest
centroid, one vectorised pass. With the default 100k rows the centroids of a few well-populated
clusters are estimated to within sampling noise.

scikit-learn's Lloyd iterations sum per-thread partial centroids, so their result depends on
the number of OpenMP threads (on the toy, kmeans-actions' ARI moved in the fourth decimal
between one and two threads). The fit runs on one OpenMP thread, so a row is the same whether it
was computed in a worker process or in the main one.
"""

from __future__ import annotations

import numpy as np

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.features import standardise, taat
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.blocks.kmeans import single_thread_kmeans
from mbbench.methods.constraints import TAAT_CONSTRAINTS, Interval, OfType


def kmeans_labels(
    features: np.ndarray, n_clusters: int, seed: int, n_init: int, max_fit_samples: int
) -> np.ndarray:
    """K-means fitted on at most ``max_fit_samples`` rows, then predicted for all rows."""
    rng = np.random.default_rng(seed)
    n_clusters = min(n_clusters, features.shape[0])
    fit_rows = features
    if features.shape[0] > max_fit_samples:
        fit_rows = features[rng.choice(features.shape[0], max_fit_samples, replace=False)]
    return single_thread_kmeans(fit_rows, n_clusters, n_init, int(rng.integers(2**31 - 1)),
                                rows=features)


class _KMeansBaseline(ClusteringMethod):
    """K-means on a feature matrix that subclasses define.

    Parameters
    ----------
    n_init : int
        K-means restarts; the best inertia wins.
    max_fit_samples : int
        Rows used to fit the centroids; every row is then assigned to its nearest one.
    standardise : bool
        Zero-mean, unit-variance features before K-means.
    """

    needs_k = True
    parameter_constraints = {
        "n_init": [Interval(int, 1)],
        "max_fit_samples": [Interval(int, 1)],
        "standardise": [OfType(bool)],
    }

    def __init__(self, n_init: int = 10, max_fit_samples: int = 100_000,
                 standardise: bool = False):
        self.n_init = n_init
        self.max_fit_samples = max_fit_samples
        self.standardise = standardise

    def features(self, data: Trajectories) -> np.ndarray:
        raise NotImplementedError

    def fit_predict(self, data, n_clusters=None, seed=0):
        if n_clusters is None or n_clusters < 1:
            raise MbbenchError(f"{self.name} needs n_clusters >= 1 (given-K track)")
        features = self.features(data)
        if self.standardise:
            features = standardise(features)
        return kmeans_labels(features, n_clusters, seed, self.n_init, self.max_fit_samples)


class KMeansActions(_KMeansBaseline):
    """K-means on every action (paper's "KM + a"); labels per transition.

    Parameters: as :class:`_KMeansBaseline` (``n_init``, ``max_fit_samples``, ``standardise``).
    """

    name = "kmeans-actions"

    def features(self, data):
        return data.actions


class KMeansTransitions(_KMeansBaseline):
    """K-means on concatenated (s, a, s', r) (paper's "KM + (s,a,s',r)"); per transition.

    Parameters: as :class:`_KMeansBaseline`, but ``standardise`` defaults to True: states,
    actions and rewards have unrelated units, and without it the largest-valued state
    dimensions decide the clusters alone.
    """

    name = "kmeans-transitions"

    def __init__(self, n_init: int = 10, max_fit_samples: int = 100_000,
                 standardise: bool = True):
        super().__init__(n_init, max_fit_samples, standardise)

    def features(self, data):
        return np.concatenate(
            [data.observations, data.actions, data.next_observations, data.rewards[:, None]],
            axis=1,
        )


class KMeansTAAT(_KMeansBaseline):
    """K-means on each trajectory's mean action, TAAT (paper's "KM + TAAT"); per episode.

    Parameters: as :class:`_KMeansBaseline`, and

    feature : str
        TAAT kind: ``mean`` (eq. 3), ``geomean`` (appendix G) or ``std-l1`` (public code).
    """

    name = "kmeans-taat"
    parameter_constraints = {**_KMeansBaseline.parameter_constraints, **TAAT_CONSTRAINTS}

    def __init__(self, n_init: int = 10, max_fit_samples: int = 100_000,
                 standardise: bool = False, feature: str = "mean"):
        super().__init__(n_init, max_fit_samples, standardise)
        self.feature = feature

    def features(self, data):
        return taat(data, self.feature)
