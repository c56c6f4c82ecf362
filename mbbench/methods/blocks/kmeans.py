"""K-means on one OpenMP thread, shared by the k-means baselines and the refinement's split
proposal.

scikit-learn's K-means parallelises its assignment step over OpenMP threads, and with ties the
labels can then depend on the thread count, i.e. on the machine. One thread keeps every stored
label reproducible on any machine.
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import KMeans
from threadpoolctl import threadpool_limits


def single_thread_kmeans(
    fit_rows: np.ndarray, n_clusters: int, n_init: int, random_state: int,
    rows: np.ndarray | None = None,
) -> np.ndarray:
    """Labels of ``rows`` (default: ``fit_rows``) under K-means fitted on ``fit_rows``."""
    model = KMeans(n_clusters, n_init=n_init, random_state=random_state)
    with threadpool_limits(limits=1, user_api="openmp"):
        if rows is None:
            return model.fit_predict(fit_rows)
        model.fit(fit_rows)
        return model.predict(rows)
