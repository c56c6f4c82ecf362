"""A Gaussian mixture with a variance floor, shared by ``gmm-bic-taat`` and the refinement's
second split proposal.

Without a floor, EM rewards components that shrink onto a few points (BIC then picks them, and
a two-way cut isolates outliers); the floor is a share of the features' mean variance, so it
means the same on every task.
"""

from __future__ import annotations

import numpy as np
from sklearn.mixture import GaussianMixture

#: the floor of gmm-bic-taat and of the split proposal: 1% of the mean feature variance
VARIANCE_FLOOR = 1e-2


def floored_mixture(features: np.ndarray, n_components: int, variance_floor: float,
                    covariance_type: str = "diag", n_init: int = 3,
                    random_state: int = 0) -> GaussianMixture:
    """A fitted mixture whose every component's variance has ``variance_floor`` times the
    features' mean variance added."""
    reg_covar = max(variance_floor * float(features.var(axis=0).mean()), 1e-12)
    model = GaussianMixture(n_components, covariance_type=covariance_type, n_init=n_init,
                            reg_covar=reg_covar, random_state=random_state)
    return model.fit(features)
