"""Clustering scores, computed from weighted contingency tables.

Transition-level ARI of per-episode labels equals the ARI of the same labels broadcast to every
step; computing it from an episode contingency table weighted by episode lengths gives exactly
that number without materialising [N] arrays.
"""

from __future__ import annotations

import numpy as np
from sklearn.metrics import mutual_info_score

from mbbench.data import Trajectories


def _codes(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct values and each entry's index among them."""
    uniques, codes = np.unique(labels, return_inverse=True)
    return uniques, codes.reshape(-1)


def contingency(a: np.ndarray, b: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Dense [n_a, n_b] table of summed weights (counts when ``weights`` is None)."""
    ua, ca = _codes(a)
    ub, cb = _codes(b)
    na, nb = ua.size, ub.size
    flat = np.bincount(ca * nb + cb, weights=weights, minlength=na * nb)
    return flat.reshape(na, nb)


def _pairs(x: np.ndarray) -> float:
    return float(np.sum(x * (x - 1.0)) / 2.0)


def adjusted_rand_index(
    a: np.ndarray, b: np.ndarray, weights: np.ndarray | None = None
) -> float:
    """Hubert-Arabie ARI; with integer ``weights`` it equals the ARI of rows repeated that often."""
    table = contingency(a, b, weights).astype(np.float64)
    n = table.sum()
    sum_comb = _pairs(table)
    sum_a = _pairs(table.sum(axis=1))
    sum_b = _pairs(table.sum(axis=0))
    total = n * (n - 1.0) / 2.0
    expected = sum_a * sum_b / total if total > 0 else 0.0
    max_index = (sum_a + sum_b) / 2.0
    if max_index == expected:  # both partitions trivial (one cluster each, or all singletons)
        return 1.0
    return float((sum_comb - expected) / (max_index - expected))


def _entropy(counts: np.ndarray) -> float:
    p = counts[counts > 0] / counts.sum()
    return float(-np.sum(p * np.log(p)))


def normalised_mutual_information(
    a: np.ndarray, b: np.ndarray, weights: np.ndarray | None = None
) -> float:
    """NMI with the arithmetic-mean normalisation (scikit-learn's default), from a table."""
    table = contingency(a, b, weights).astype(np.float64)
    h_a, h_b = _entropy(table.sum(axis=1)), _entropy(table.sum(axis=0))
    if h_a == 0.0 and h_b == 0.0:
        return 1.0
    if h_a == 0.0 or h_b == 0.0:
        return 0.0
    mi = mutual_info_score(None, None, contingency=table)
    return float(mi / ((h_a + h_b) / 2.0))


def majority_vote(data: Trajectories, step_labels: np.ndarray) -> np.ndarray:
    """[E] the most frequent per-step label of each episode (ties: the smallest label)."""
    uniques, codes = _codes(step_labels)
    n_codes = uniques.size
    counts = np.bincount(data.episode_index * n_codes + codes,
                         minlength=data.n_episodes * n_codes).reshape(data.n_episodes, n_codes)
    return uniques[np.argmax(counts, axis=1)]


def score_labels(data: Trajectories, labels: np.ndarray) -> dict[str, float | int]:
    """All scores of one labelling: ARI over transitions (primary) and episodes, NMI, K.

    ``labels`` is per episode ([E]) or per transition ([N]); the evaluator has validated it.
    """
    truth = data.labels
    if labels.shape[0] == data.n_episodes:
        episode_labels = labels
        weights = data.episode_lengths
        ari = adjusted_rand_index(truth, labels, weights)
        nmi = normalised_mutual_information(truth, labels, weights)
    else:
        step_truth = data.step_labels()
        ari = adjusted_rand_index(step_truth, labels)
        nmi = normalised_mutual_information(step_truth, labels)
        episode_labels = majority_vote(data, labels)
    return {
        "ari": ari,
        "ari_episode": adjusted_rand_index(truth, episode_labels),
        "nmi": nmi,
        "k_estimated": int(np.unique(labels).size),
        "k_true": data.n_behaviours,
    }
