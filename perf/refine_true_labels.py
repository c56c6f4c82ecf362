"""The refinement's held-out test on a dataset's true labels: how far each behaviour is from its
nearest other, against how far two random halves of one behaviour are, beside the floor.

Where behaviours measure under ``merge_divergence`` (the floor of every line), no setting of
the relative line can keep them apart; where random halves measure near the behaviours, no
line can tell them apart. The noisy toy is the case in docs/refinement.md.

Run: python perf/refine_true_labels.py toy-noisy --seeds 0,1 --test-steps 400,1600
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from mbbench import catalog
from mbbench.methods.blocks.refinement import Refinement
from mbbench.methods.blocks.refinement_config import RefinementConfig


def measure(data, test_steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """([K] each behaviour's divergence to its nearest other, [K] its random halves')."""
    config = RefinementConfig(refine_test_steps=test_steps)
    rng = np.random.default_rng([seed, 1])
    refinement = Refinement(data, config.settings(data.n_episodes), rng,
                            torch.Generator().manual_seed(seed))
    truth = np.unique(data.labels, return_inverse=True)[1].astype(np.int64)
    k = int(truth.max()) + 1
    pairwise = refinement.held_out_divergence(truth, k)[0]
    nearest = np.min(pairwise + np.diag(np.full(k, np.inf)), axis=1)
    halves = truth * 2 + (rng.random(truth.size) < 0.5)
    split = refinement.held_out_divergence(halves, 2 * k, siblings_only=np.arange(2 * k) // 2)[0]
    return nearest, split[2 * np.arange(k), 2 * np.arange(k) + 1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--test-steps", default="400")
    args = parser.parse_args()
    data = catalog.load_dataset(catalog.canonical_id(args.dataset))
    print(f"floor (merge_divergence): {RefinementConfig().merge_divergence}")
    for steps in (int(s) for s in args.test_steps.split(",")):
        for seed in (int(s) for s in args.seeds.split(",")):
            nearest, halves = measure(data, steps, seed)
            print(f"test steps {steps}, seed {seed}: nearest other behaviour "
                  f"{np.round(nearest, 3).tolist()}; random halves {np.round(halves, 3).tolist()}")


if __name__ == "__main__":
    main()
