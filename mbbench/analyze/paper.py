"""The paper's analyses of multi-behaviour data, on any labelled dataset (``mbbench analyze
paper``).

* :func:`separation` (Table 2): silhouette, Calinski-Harabasz and Davies-Bouldin of the true
  labels on single actions (``per_behaviour`` sampled actions per behaviour, as the paper's
  5,000) and on TAAT (every trajectory).
* :func:`observation_1` (Observation 1, appendix B.1): the mean of the lowest p% of pairwise
  action distances within a behaviour (delta_same) and between two behaviours (delta_diff), for
  p from 5 to 100%; the ratio delta_same / delta_diff, and the full matrix at 5%.
* :func:`wlln` (appendix B.2): the mean distance of a window's mean action to its behaviour's
  mean action, for windows of L consecutive steps: TAAT's convergence with trajectory length.
* :func:`mcs_success` (appendix B.3): how often the Monte-Carlo search's most compact g-subset
  of TAATs holds a single behaviour, over ``runs`` searches per g.

Each returns a :class:`pandas.DataFrame` whose rows are what the CSVs under
``leaderboard/analyses/`` hold; :mod:`mbbench.analyze.report` draws and writes them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy.spatial.distance import cdist
from sklearn.metrics import calinski_harabasz_score, davies_bouldin_score, silhouette_score

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.features import taat
from mbbench.methods.behaviour_aware.seed_set import distance_matrix, monte_carlo_search

PERCENTILES = tuple(range(5, 101, 5))
WINDOWS = (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000)
G_VALUES = tuple(range(2, 21))


def _labelled(data: Trajectories) -> np.ndarray:
    if not data.has_labels:
        raise MbbenchError(f"{data.metadata.get('id', 'dataset')}: the analyses need the "
                           "ground-truth labels of every episode")
    return data.labels


def sampled_actions(data: Trajectories, per_behaviour: int, rng: np.random.Generator
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``per_behaviour`` random actions of every behaviour and their labels."""
    step_labels = data.broadcast(_labelled(data))
    rows = np.concatenate([
        rng.choice(np.flatnonzero(step_labels == b),
                   min(per_behaviour, int((step_labels == b).sum())), replace=False)
        for b in np.unique(step_labels)])
    return data.actions[rows].astype(np.float64), step_labels[rows]


def separation(data: Trajectories, per_behaviour: int = 5000, seed: int = 0) -> pd.DataFrame:
    """Table 2's three scores of the true labels on single actions and on TAAT."""
    actions, action_labels = sampled_actions(data, per_behaviour, np.random.default_rng(seed))
    rows = []
    for feature, points, labels in (("TAAT", taat(data), _labelled(data)),
                                    ("action", actions, action_labels)):
        rows.append({"feature": feature, "points": int(points.shape[0]),
                     "silhouette": float(silhouette_score(points, labels)),
                     "calinski_harabasz": float(calinski_harabasz_score(points, labels)),
                     "davies_bouldin": float(davies_bouldin_score(points, labels))})
    return pd.DataFrame(rows)


def _lower_means(distances: np.ndarray, percentiles: Sequence[int]) -> np.ndarray:
    """Mean of the lowest p% of ``distances`` for every p."""
    ordered = np.sort(distances, axis=None)
    sums = np.concatenate([[0.0], np.cumsum(ordered, dtype=np.float64)])
    counts = np.maximum(1, np.round(np.asarray(percentiles) / 100 * ordered.size).astype(int))
    return sums[counts] / counts


def observation_1(data: Trajectories, per_behaviour: int = 2000, seed: int = 0,
                  percentiles: Sequence[int] = PERCENTILES) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(ratio delta_same / delta_diff per percentile, the behaviour x behaviour matrix of
    lower-5% mean distances). delta_same pairs distinct actions of one behaviour."""
    actions, labels = sampled_actions(data, per_behaviour, np.random.default_rng(seed))
    behaviours = np.unique(labels)
    means = {}
    for i, p in enumerate(behaviours):
        for q in behaviours[i:]:
            d = cdist(actions[labels == p], actions[labels == q]).astype(np.float32)
            if p == q:
                d = d[np.triu_indices(d.shape[0], k=1)]
            means[(p, q)] = means[(q, p)] = _lower_means(d, percentiles)
    same = np.mean([means[(b, b)] for b in behaviours], axis=0)
    diff = np.mean([means[(p, q)] for p in behaviours for q in behaviours if p != q], axis=0)
    curve = pd.DataFrame({"percentile": list(percentiles), "delta_same": same,
                          "delta_diff": diff, "ratio": same / diff})
    at5 = list(percentiles).index(5) if 5 in percentiles else 0
    matrix = pd.DataFrame([[means[(p, q)][at5] for q in behaviours] for p in behaviours],
                          index=behaviours, columns=behaviours)
    return curve, matrix


def wlln(data: Trajectories, windows: Sequence[int] = WINDOWS) -> pd.DataFrame:
    """Mean distance of a window's mean action to its behaviour's mean action, per window
    length L (episodes cut into non-overlapping windows of L steps; remainders dropped)."""
    step_labels = data.broadcast(_labelled(data))
    behaviours = np.unique(step_labels)
    centre = np.stack([data.actions[step_labels == b].mean(axis=0) for b in behaviours])
    centre_of_step = centre[np.searchsorted(behaviours, step_labels)]
    cumulative = np.concatenate([np.zeros((1, data.act_dim)),
                                 np.cumsum(data.actions, axis=0, dtype=np.float64)])
    position = np.arange(data.n_transitions) - data.episode_starts[data.episode_index]
    rows = []
    for length in windows:
        # a window ends at a step whose position in its episode is L-1, 2L-1, ... (whole windows)
        ends = np.flatnonzero((position + 1) % length == 0)
        if ends.size == 0:
            continue
        window_means = (cumulative[ends + 1] - cumulative[ends + 1 - length]) / length
        distance = np.linalg.norm(window_means - centre_of_step[ends], axis=1)
        rows.append({"window": int(length), "windows": int(ends.size),
                     "mean_distance": float(distance.mean())})
    return pd.DataFrame(rows)


def mcs_success(data: Trajectories, g_values: Sequence[int] = G_VALUES, runs: int = 100,
                z: int = 20_000, seed: int = 0) -> pd.DataFrame:
    """Per g, the share of ``runs`` Monte-Carlo searches (z subsets each) whose most compact
    g-subset of TAATs holds one behaviour only."""
    labels = _labelled(data)
    features = taat(data).astype(np.float32)
    distances = distance_matrix(features)
    rng = np.random.default_rng(seed)
    rows = []
    for g in g_values:
        found = [monte_carlo_search(features, rng, z, g, distances) for _ in range(runs)]
        pure = [np.unique(labels[subset]).size == 1 for subset in found]
        rows.append({"g": int(g), "runs": runs, "z": z, "success_rate": float(np.mean(pure))})
    return pd.DataFrame(rows)
