"""Can two clusters under the merge test's minimum be judged against each other?

The refinement judges a cluster under ``judge_min`` (``split_min / 2``) trajectories by the
larger clusters' held-out policies only (dissolved into them, or kept as a behaviour of its
own); two such clusters are never compared. This probe measures what a comparison would see. On the
imbalanced toy (behaviours of 40, 40, 24, 24, 8 and 8 trajectories) it cuts behaviour 2 into
three fragments of 8, runs one merge step on the planted labels and prints, for every pair of
small clusters, the held-out advantage both ways round: fragment pairs are one behaviour,
the others two.

Run: python perf/small_pair_probe.py --separation 0.25 --seeds 0,1,2,3,4,5
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np
import torch

from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.methods import make_method
from mbbench.methods.blocks import refinement

#: the planted clusters: behaviour 2's fragments (2, 6, 7) and the two weak behaviours (4, 5)
FRAGMENTS = (2, 6, 7)
SMALL = (2, 4, 5, 6, 7)


def one_way_gaps(data, labels: np.ndarray, seed: int) -> np.ndarray:
    """[K, K] the merge step's held-out advantage of cluster i's policy over j's on i's
    held-out trajectories, before the smaller way round is taken."""
    recorded: list[np.ndarray] = []
    measure = refinement._supported_gap

    def keep(*args):
        recorded.append(measure(*args))
        return recorded[-1]

    refinement._supported_gap = keep
    try:
        method = make_method("behaviour-aware-refined")
        run = refinement.Refinement(data, method.settings(data.n_episodes),
                                    np.random.default_rng(seed),
                                    torch.Generator().manual_seed(seed))
        run.merge(labels)
    finally:
        refinement._supported_gap = measure
    return np.array(recorded)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--separation", type=float, default=0.25, help="the toy's (default 0.25)")
    parser.add_argument("--seeds", default="0,1,2")
    args = parser.parse_args()
    torch.set_num_threads(1)
    data = make_toy_dataset(ToyConfig(separation=args.separation), "imbalanced")
    planted = data.labels.copy()
    members = np.flatnonzero(data.labels == 2)
    planted[members[8:16]], planted[members[16:24]] = 6, 7
    pairs = {"one behaviour": [], "two behaviours": []}
    for seed in (int(s) for s in args.seeds.split(",")):
        gaps = one_way_gaps(data, planted, seed)
        for i, j in itertools.combinations(SMALL, 2):
            kind = "one behaviour" if {i, j} <= set(FRAGMENTS) else "two behaviours"
            pairs[kind].append((gaps[i, j], gaps[j, i]))
    for kind, values in pairs.items():
        both = np.array(values)
        smaller, mean = both.min(axis=1), both.mean(axis=1)
        print(f"{kind} ({len(both)} pairs): smaller way round {smaller.min():+.3f} .. "
              f"{smaller.max():+.3f}; mean of both ways {mean.min():+.3f} .. {mean.max():+.3f}")


if __name__ == "__main__":
    main()
