"""A labelling's clusters as training sets: which clusters are big enough to learn from.

Labels are per episode or per transition (the evaluator accepts both), so a cluster is a set of
rows. Clusters holding less than ``min_share`` of the transitions (1% by default) are recorded
with their size and skipped: a policy trained on a few hundred steps says nothing about the
clustering.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError

MIN_SHARE = 0.01


@dataclass(frozen=True)
class Cluster:
    label: int
    rows: np.ndarray  # transition indices
    episodes: int  # episodes with at least one row in the cluster
    mean_return: float  # mean return of its whole episodes in the data (Uni-offline's choice)


def clusters(data: Trajectories, labels: np.ndarray, min_share: float = MIN_SHARE
             ) -> tuple[list[Cluster], dict[int, int]]:
    """(the trainable clusters, {skipped label: its transitions})."""
    labels = np.asarray(labels)
    if labels.shape[0] == data.n_episodes:
        step_labels = data.broadcast(labels)
    elif labels.shape[0] == data.n_transitions:
        step_labels = labels
    else:
        raise MbbenchError(f"{labels.shape[0]} labels for {data.n_episodes} episodes / "
                           f"{data.n_transitions} transitions")
    episode_of_row = data.episode_index
    returns = data.episode_returns
    kept, skipped = [], {}
    for label in np.unique(step_labels):
        rows = np.flatnonzero(step_labels == label)
        if rows.size < min_share * data.n_transitions:
            skipped[int(label)] = int(rows.size)
            continue
        episodes = np.unique(episode_of_row[rows])
        kept.append(Cluster(int(label), rows, int(episodes.size),
                            float(returns[episodes].mean())))
    return kept, skipped


def uni_offline(kept: list[Cluster]) -> Cluster:
    """The cluster whose episodes have the highest mean return in the data: choosable without
    any online evaluation."""
    if not kept:
        raise MbbenchError("no cluster is large enough to train on")
    return max(kept, key=lambda c: (c.mean_return, -c.label))
