"""GMM-BIC on TAAT: a Gaussian mixture whose K is chosen by the Bayesian information criterion.

With HDBSCAN (:mod:`.hdbscan_taat`), it answers whether the paper's deep method beats simple,
well-known ways to choose K.
"""

from __future__ import annotations

import numpy as np

from mbbench.features import taat_features
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.blocks.mixture import VARIANCE_FLOOR, floored_mixture
from mbbench.methods.constraints import TAAT_CONSTRAINTS, Interval, Options


class GMMBICTAAT(ClusteringMethod):
    """Gaussian mixture on TAAT, K in 1..max_k chosen by the lowest BIC.

    Parameters
    ----------
    max_k : int
        Largest number of components tried.
    covariance_type : str
        scikit-learn's covariance type; "diag" keeps BIC's penalty sane in 20+ dimensions.
    n_init : int
        EM restarts per K.
    min_points_per_component : int
        K is at most n_episodes / this.
    variance_floor : float
        Variance added to every component, as a share of the mean feature variance.
    standardise : bool
        Standardise TAAT first.
    feature : str
        TAAT kind (mean, geomean, std-l1).
    """

    name = "gmm-bic-taat"
    needs_k = False
    parameter_constraints = {
        "max_k": [Interval(int, 1)],
        "covariance_type": [Options(("full", "tied", "diag", "spherical"))],
        "n_init": [Interval(int, 1)],
        "min_points_per_component": [Interval(int, 1)],
        "variance_floor": [Interval(float, 0)],
        **TAAT_CONSTRAINTS,
    }

    def __init__(self, max_k: int = 12, covariance_type: str = "diag", n_init: int = 3,
                 min_points_per_component: int = 5, variance_floor: float = VARIANCE_FLOOR,
                 standardise: bool = False, feature: str = "mean"):
        self.max_k = max_k
        self.covariance_type = covariance_type
        self.n_init = n_init
        self.min_points_per_component = min_points_per_component
        self.variance_floor = variance_floor
        self.standardise = standardise
        self.feature = feature

    def fit_predict(self, data, n_clusters=None, seed=0):
        features = taat_features(data, self.feature, self.standardise)
        n = features.shape[0]
        if n < 2:
            return np.zeros(n, dtype=np.int64)
        rng = np.random.default_rng(seed)
        largest_k = max(1, min(self.max_k, n // self.min_points_per_component))
        best_bic, best_model = np.inf, None
        for k in range(1, largest_k + 1):
            model = floored_mixture(features, k, self.variance_floor, self.covariance_type,
                                    self.n_init, int(rng.integers(2**31 - 1)))
            bic = model.bic(features)
            if bic < best_bic:
                best_bic, best_model = bic, model
        return best_model.predict(features)
