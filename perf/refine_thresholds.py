"""The evidence behind behaviour-aware-refined's line between one behaviour and two, from the
true labels.

For each dataset:
* **one behaviour split in two**: the refinement's split proposal (TAAT 2-means, then a
  Policy-Guided 2-means) applied to every true behaviour; the held-out divergence of the two
  halves is what a split of a single behaviour scores, and its *ratio* to that behaviour's
  divergence from its nearest other behaviour must stay under ``relative_divergence``;
* **two behaviours**: the held-out divergence of every pair of true behaviours, and its ratio
  to either one's nearest third behaviour, which must reach ``relative_divergence``.

Two refinement seeds per dataset. Run: python perf/refine_thresholds.py ID [ID ...]
(e.g. toy mbbench/hopper/standard-noisy-v1 mbbench/halfcheetah/standard-noisy-v0)
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import numpy as np
import torch

from mbbench import catalog
from mbbench.methods.behaviour_aware.refined import BehaviourAwareRefined
from mbbench.methods.blocks.refinement import Refinement


@dataclass
class Evidence:
    """Divergences and their ratios to the dataset's scale, for each side of the line."""

    one: list[float] = field(default_factory=list)  # halves of one behaviour
    one_ratio: list[float] = field(default_factory=list)
    two: list[float] = field(default_factory=list)  # pairs of behaviours
    two_ratio: list[float] = field(default_factory=list)


def evidence(dataset_id: str, seeds: int = 2) -> Evidence:
    """Both sides of the line over ``seeds`` refinement seeds."""
    data = catalog.load_dataset(dataset_id)
    settings = BehaviourAwareRefined().settings(data.n_episodes)
    found = Evidence()
    for seed in range(seeds):
        refinement = Refinement(data, settings, np.random.default_rng(seed),
                                torch.Generator().manual_seed(seed))
        truth = data.labels.copy()
        k = int(truth.max()) + 1
        pairwise = np.maximum(refinement.held_out_divergence(truth, k)[0], 0)
        others = pairwise + np.diag(np.full(k, np.inf))
        for a, b in zip(*np.triu_indices(k, 1), strict=True):
            third = np.delete(np.minimum(others[a], others[b]), [a, b])
            found.two.append(float(pairwise[a, b]))
            if third.size:
                found.two_ratio.append(float(pairwise[a, b] / third.min()))
        labels, policies = refinement.reassign(truth)
        units, parent = refinement.propose_splits(labels, policies, np.arange(k))
        if parent.size > k:  # some split was proposed
            sibling = refinement.held_out_divergence(units, int(units.max()) + 1)[0]
            for cluster in np.unique(parent):
                halves = np.flatnonzero(parent == cluster)
                if halves.size == 2:
                    found.one.append(float(sibling[halves[0], halves[1]]))
                    if k > 1:
                        found.one_ratio.append(found.one[-1] / others[cluster].min())
    return found


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("datasets", nargs="+")
    parser.add_argument("--seeds", type=int, default=2)
    args = parser.parse_args()
    defaults = BehaviourAwareRefined()
    print(f"line: two behaviours from {defaults.relative_divergence} of the nearest other's "
          f"divergence, never under {defaults.merge_divergence}")
    for dataset_id in args.datasets:
        e = evidence(dataset_id, args.seeds)
        halves = (f"max {max(e.one):.3f}, ratio max {max(e.one_ratio):.2f} over {len(e.one)}"
                  if e.one else "no split proposed")
        ratio = f"{min(e.two_ratio):.2f}" if e.two_ratio else "— (no third behaviour)"
        print(f"{dataset_id}: one behaviour split: {halves}; two behaviours: min "
              f"{min(e.two):.3f} (median {np.median(e.two):.3f}), ratio min {ratio}")


if __name__ == "__main__":
    main()
