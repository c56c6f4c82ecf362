"""Step 2 (section 5.1): extract a uni-behaviour seed set from the densest region of TAAT space.

Monte-Carlo search (MCS, assumption 2): draw ``z`` random subsets of ``g`` distinct
trajectories, keep the one whose mean pairwise TAAT distance is smallest; then take the ``g2``
trajectories nearest to that subset's centroid as the seed set.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

#: Up to this many trajectories the full pairwise distance matrix (float32, 256 MB at most) is
#: precomputed and subsets are scored by gathering from it; above, per chunk of subsets.
MATRIX_LIMIT = 8000
CHUNK = 1 << 16


def _subset_costs(subsets: np.ndarray, features: np.ndarray, flat: np.ndarray | None) -> np.ndarray:
    """Sum of pairwise distances within each row of ``subsets`` (inf where a row repeats)."""
    n, g = features.shape[0], subsets.shape[1]
    cost = np.zeros(subsets.shape[0], dtype=np.float32)
    repeated = np.zeros(subsets.shape[0], dtype=bool)
    for i in range(g):
        for j in range(i + 1, g):
            left, right = subsets[:, i], subsets[:, j]
            repeated |= left == right
            if flat is not None:
                cost += flat[left * n + right]
            else:
                cost += np.linalg.norm(features[left] - features[right], axis=1)
    cost[repeated] = np.inf  # a subset must hold g distinct trajectories
    return cost


def distance_matrix(features: np.ndarray) -> np.ndarray | None:
    """The flattened float32 pairwise distances the search scores subsets with, or None above
    ``MATRIX_LIMIT`` trajectories (then distances are computed per chunk)."""
    features = np.asarray(features, dtype=np.float32)
    if features.shape[0] > MATRIX_LIMIT:
        return None
    return cdist(features, features).astype(np.float32).ravel()


def monte_carlo_search(
    features: np.ndarray, rng: np.random.Generator, z: int = 1_000_000, g: int = 6,
    distances: np.ndarray | None = None,
) -> np.ndarray:
    """Indices of the most compact of ``z`` random ``g``-subsets (least mean pairwise distance).

    Subsets are drawn with replacement across draws and scored in chunks; a draw that repeats
    a trajectory is discarded (scored inf), which for g << n wastes a fraction ~g^2 / 2n.
    ``distances`` (from :func:`distance_matrix`) saves recomputing them over many searches.
    """
    n = features.shape[0]
    if n <= g:
        return np.arange(n)
    features = np.asarray(features, dtype=np.float32)
    flat = distance_matrix(features) if distances is None else distances
    index_type = np.int32 if n * n < 2**31 else np.int64
    best_cost, best = np.inf, None
    for start in range(0, z, CHUNK):
        subsets = rng.integers(0, n, size=(min(CHUNK, z - start), g), dtype=index_type)
        cost = _subset_costs(subsets, features, flat)
        i = int(np.argmin(cost))
        if cost[i] < best_cost:
            best_cost, best = float(cost[i]), subsets[i]
    if best is None:  # every draw repeated a trajectory (only possible for n close to g)
        return np.arange(g)
    return np.sort(best.astype(np.int64))


def seed_set(
    features: np.ndarray, rng: np.random.Generator, z: int, g: int, g2: int
) -> np.ndarray:
    """The ``g2`` trajectories nearest the centroid of the MCS subset (at least the subset)."""
    compact = monte_carlo_search(features, rng, z, g)
    centroid = features[compact].mean(axis=0)
    distance = np.linalg.norm(features - centroid, axis=1)
    size = int(np.clip(g2, len(compact), features.shape[0]))
    return np.sort(np.argpartition(distance, size - 1)[:size])
