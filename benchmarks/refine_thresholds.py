"""The evidence behind behaviour-aware-refined's two thresholds, from the true labels.

For each dataset:
* **one behaviour split in two**: the refinement's split proposal (TAAT 2-means, then a
  Policy-Guided 2-means) applied to every true behaviour; the held-out divergence of the two
  halves is what a split of a single behaviour scores (it must stay under ``split_divergence``);
* **two behaviours**: the held-out divergence of every pair of true behaviours (it must reach
  ``split_divergence`` for a merged pair to be split, and stay above ``merge_divergence``).

Two refinement seeds per dataset. Run: python benchmarks/refine_thresholds.py ID [ID ...]
(e.g. toy mbbench/hopper/standard-noisy-v1 mbbench/halfcheetah/standard-noisy-v0)
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from mbbench import catalog
from mbbench.methods.behaviour_aware.refine import Refinement
from mbbench.methods.behaviour_aware.refined import BehaviourAwareRefined


def divergences(dataset_id: str, seeds: int = 2) -> tuple[list[float], list[float]]:
    """(sibling divergences of single behaviours split in two, pairwise divergences of true
    behaviours) over ``seeds`` refinement seeds."""
    data = catalog.load_dataset(dataset_id)
    settings = BehaviourAwareRefined().settings(data.n_episodes)
    one, two = [], []
    for seed in range(seeds):
        refinement = Refinement(data, settings, np.random.default_rng(seed),
                                torch.Generator().manual_seed(seed))
        truth = data.labels.copy()
        k = int(truth.max()) + 1
        pairwise = refinement.held_out_divergence(truth, k)
        two += pairwise[np.triu_indices(k, 1)].tolist()
        labels, policies = refinement.reassign(truth)
        units, parent = refinement.propose_splits(labels, policies, np.arange(k))
        if parent.size > k:  # some split was proposed
            sibling = refinement.held_out_divergence(units, int(units.max()) + 1)
            for cluster in np.unique(parent):
                halves = np.flatnonzero(parent == cluster)
                if halves.size == 2:
                    one.append(float(sibling[halves[0], halves[1]]))
    return one, two


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("datasets", nargs="+")
    parser.add_argument("--seeds", type=int, default=2)
    args = parser.parse_args()
    defaults = BehaviourAwareRefined()
    print(f"thresholds: split at >= {defaults.split_divergence}, "
          f"merge under {defaults.merge_divergence}")
    for dataset_id in args.datasets:
        one, two = divergences(dataset_id, args.seeds)
        halves = f"max {max(one):.3f} over {len(one)}" if one else "no split proposed"
        print(f"{dataset_id}: one behaviour split: {halves}; "
              f"two behaviours: min {min(two):.3f}, median {np.median(two):.3f}")


if __name__ == "__main__":
    main()
