"""The refinement's cluster-policy fit under three Adam implementations, in one run.

The policy fits are most of the refinement's time (a profile of behaviour-aware-refined on
Pen's fresh mixed data: 61% in ``ClusterPolicies.fit``, 27% in the state classifier's fit), and
their optimiser is torch's plain per-parameter Adam loop. This times the same fit (6 policies,
the refinement's sizes) with the plain loop, ``foreach=True`` and ``fused=True``, interleaved,
and prints each as a ratio to the plain loop.

Run: python perf/bench_refinement_fit.py [--repeats 5] [--steps 400]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.methods.blocks.cluster_policies import ClusterPolicies, StepSample
from mbbench.methods.blocks.refinement_config import RefinementConfig

OPTIMISERS = {"plain": {"foreach": False}, "foreach": {"foreach": True}, "fused": {"fused": True}}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=RefinementConfig.refine_test_steps)
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = RefinementConfig()
    data = make_toy_dataset(ToyConfig())
    sample = StepSample.of(data, config.refine_steps_per_trajectory, np.random.default_rng(0))
    seconds: dict[str, list[float]] = {name: [] for name in OPTIMISERS}
    for _ in range(args.repeats):
        for name, options in OPTIMISERS.items():
            generator = torch.Generator().manual_seed(0)
            policies = ClusterPolicies(6, sample, config.refine_hidden, generator,
                                       config.refine_learning_rate)
            policies.optimiser = torch.optim.Adam(
                [*policies.mean.parameters(), policies.log_std],
                lr=config.refine_learning_rate, **options)
            start = time.perf_counter()
            policies.fit(data.labels, args.steps, config.refine_batch_size, generator)
            seconds[name].append(time.perf_counter() - start)
    plain = np.median(seconds["plain"])
    for name, times in seconds.items():
        print(f"{name:8s} median {np.median(times):.2f} s over {args.repeats}: "
              f"{plain / np.median(times):.2f}x the plain loop")


if __name__ == "__main__":
    main()
