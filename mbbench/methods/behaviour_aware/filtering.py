"""Step 4 (section 5.2.3): filter the remaining trajectories with the PU filter until the
membership of the seed set converges.

A trajectory's probability is the mean of its steps' probabilities. With
``steps_per_trajectory = k > 0`` it is estimated from k steps drawn uniformly (with
replacement) from the trajectory, once per cluster, which makes a round's inference cost
independent of episode length. Each round: train (or continue training) the filter on the
current seed set, score the remaining trajectories, threshold at the valley of their density;
the new seed set is the initial one plus every trajectory above the threshold (so trajectories
added in a round can leave in a later one, but the anchor from step 2 stays). Rounds stop when
no more than ``tolerance`` of the remaining trajectories change membership, or after
``max_rounds``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from mbbench.data import Trajectories, segment_sums
from mbbench.methods.behaviour_aware.negatives import Pools
from mbbench.methods.behaviour_aware.pu_filter import PUFilter, bootstrap_seed
from mbbench.methods.behaviour_aware.threshold import Threshold, adaptive_threshold


@dataclass
class ClusterResult:
    """What one cluster extraction found, for the stop check and the diagnostics."""

    members: np.ndarray  # episode indices of the cluster
    threshold: Threshold  # of the last round
    probabilities: np.ndarray  # [R] of the remaining trajectories, last round
    rounds: list[dict] = field(default_factory=list)


def sampled_rows(data: Trajectories, episodes: np.ndarray, k: int, rng: np.random.Generator
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Rows to score and the [R + 1] segment offsets that group them by episode."""
    if k <= 0:
        rows = data.rows_of_episodes(episodes)
        counts = data.episode_lengths[episodes]
    else:
        lengths = data.episode_lengths[episodes]
        offsets = np.floor(rng.random((episodes.size, k)) * lengths[:, None]).astype(np.int64)
        rows = (data.episode_starts[episodes][:, None] + offsets).reshape(-1)
        counts = np.full(episodes.size, k)
    return rows, np.concatenate([[0], np.cumsum(counts)])


def extract_cluster(
    data: Trajectories,
    pairs: np.ndarray,
    remaining: np.ndarray,
    initial_seed: np.ndarray,
    box: tuple[np.ndarray, np.ndarray],
    config,
    rng: np.random.Generator,
    generator: torch.Generator,
    device: torch.device,
) -> ClusterResult:
    """Grow ``initial_seed`` into the cluster of its behaviour among ``remaining`` episodes."""
    score_rows, score_offsets = sampled_rows(data, remaining, config.steps_per_trajectory, rng)
    pu = PUFilter(pairs.shape[1], config, generator, device)
    members = initial_seed
    rounds: list[dict] = []
    for round_index in range(config.max_rounds):
        outside = np.setdiff1d(remaining, members, assume_unique=True)
        pools = Pools(data.rows_of_episodes(members), data.rows_of_episodes(outside), *box)
        samples = bootstrap_seed(rng, data.episode_starts[members],
                                 data.episode_lengths[members], config.n_members)
        fresh = round_index == 0 or not config.warm_start
        if fresh and round_index > 0:  # Algorithm 1: a new classifier every round
            pu = PUFilter(pairs.shape[1], config, generator, device)
        steps = config.train_steps if fresh else config.warm_steps
        pu.fit(pairs, data.obs_dim, samples, pools, rng, steps)
        step_probs = pu.probabilities(pairs[score_rows])
        probs = segment_sums(step_probs, score_offsets) / np.diff(score_offsets)
        threshold = adaptive_threshold(probs, config.threshold, config.valley,
                                       config.min_valley_depth, config.kde_bandwidth,
                                       config.threshold_grid, config.poly_bins,
                                       config.poly_degree)
        if threshold.value is None:  # unimodal: all join, or none, by where the mode lies
            above = remaining if np.median(probs) > config.unimodal_join_median else members
        else:
            above = remaining[probs > threshold.value]
        new_members = np.union1d(initial_seed, above)
        changed = np.setxor1d(new_members, members).size
        rounds.append({
            "round": round_index, "seed_size": int(members.size), "threshold": threshold.value,
            "members": int(new_members.size), "changed": int(changed),
            "vote_weights": pu.vote_weights.round(4).tolist(),
        })
        members = new_members
        if changed <= config.tolerance * remaining.size:
            break
    return ClusterResult(members, threshold, probs, rounds)
