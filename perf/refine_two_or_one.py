"""Two policies or one, on a dataset's true labels: the refinement's held-out divergence beside
the held-out gain of two policies over one.

The divergence compares two clusters' held-out policies on each other's trajectories, so it
needs a line (relative, with a floor) to tell one behaviour from two. The *gain* asks instead
whether a second policy predicts unseen trajectories better than one: policies learn from a
random half of each of the two clusters and one more from both halves together; on the other
half, each trajectory's mean log-density (per step and action dimension) under its own
cluster's policy minus under the joint one. One behaviour cut in two loses by the gain (each
side's policy has half the data), two behaviours win; and every trajectory is scored only by
policies that learned from its own cluster's states, so one behaviour seen in two regions of
the state space is not penalised by extrapolation.

Three kinds of pairs, from the true labels: every two behaviours; random halves of one
behaviour; the split proposal's halves of one behaviour (TAAT 2-means, then a Policy-Guided
2-means inside it), the pairs the split test must keep whole.

Run: python perf/refine_two_or_one.py toy-noisy,toy --seeds 0,1
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import torch

from mbbench import catalog
from mbbench.methods.blocks.cluster_policies import MemberRows
from mbbench.methods.blocks.refinement import Refinement
from mbbench.methods.blocks.refinement_config import RefinementConfig


def joint_gain(refinement: Refinement, units: np.ndarray, pairs: list[tuple[int, int]]
               ) -> np.ndarray:
    """[P, 2] for each pair, per side, the median over the side's held-out trajectories of
    (fit under its own side's policy) - (fit under the pair's joint policy)."""
    settings, sample = refinement.settings, refinement.sample
    n_units = int(units.max()) + 1
    test = refinement.rng.random(units.size) < 0.5
    learners = np.where(test, -1, units)
    own = refinement._policies(n_units)
    own.fit(learners, settings.test_steps, settings.batch_size, refinement.generator)
    joint = refinement._policies(len(pairs))  # the refinement's own kind of policies
    draws = MemberRows.of_sets([np.flatnonzero(np.isin(learners[sample.owner], pair))
                                for pair in pairs])
    joint.fit_draws(draws, settings.test_steps, settings.batch_size, refinement.generator)
    dims = sample.actions.shape[1]
    own_fit = own.trajectory_fit() / dims
    joint_fit = joint.trajectory_fit() / dims
    out = np.zeros((len(pairs), 2))
    for p, pair in enumerate(pairs):
        for side, unit in enumerate(pair):
            held = test & (units == unit)
            out[p, side] = np.median(own_fit[held, unit] - joint_fit[held, p])
    return out


def measure(data, seed: int) -> dict:
    """Both statistics on the three kinds of pairs (see the module docstring)."""
    config = RefinementConfig()
    rng = np.random.default_rng([seed, 1])
    refinement = Refinement(data, config.settings(data.n_episodes), rng,
                            torch.Generator().manual_seed(seed))
    truth = np.unique(data.labels, return_inverse=True)[1].astype(np.int64)
    k = int(truth.max()) + 1
    behaviours = [(i, j) for i in range(k) for j in range(i + 1, k)]
    out = {"divergence": {}, "gain": {}}
    pairwise = refinement.held_out_divergence(truth, k)[0]
    out["divergence"]["two"] = [pairwise[i, j] for i, j in behaviours]
    out["gain"]["two"] = joint_gain(refinement, truth, behaviours).tolist()
    siblings = [(2 * c, 2 * c + 1) for c in range(k)]
    halves = {"random": truth * 2 + (rng.random(truth.size) < 0.5)}
    policies = refinement._policies(k)
    policies.fit(truth, config.refine_steps * config.refine_pg_rounds, config.refine_batch_size,
                 refinement.generator)
    saved = refinement.settings
    refinement.settings = dataclasses.replace(saved, split_min=2)  # every behaviour proposed
    units, parent = refinement.propose_splits(truth, policies, np.arange(k))
    refinement.settings = saved
    # units are renumbered by _compact; rebuild the sibling numbering 2c / 2c + 1
    first_unit = np.array([np.min(units[truth == c]) for c in range(k)])
    halves["split"] = 2 * truth + (units != first_unit[truth])
    for name, cut in halves.items():
        divergence = refinement.held_out_divergence(cut, 2 * k,
                                                    siblings_only=np.arange(2 * k) // 2)[0]
        out["divergence"][name] = [divergence[a, b] for a, b in siblings]
        out["gain"][name] = joint_gain(refinement, cut, siblings).tolist()
    return out


def summary(values) -> str:
    values = np.asarray(values, dtype=float)
    return f"{values.min():+.3f} .. {values.max():+.3f} (median {np.median(values):+.3f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--out")
    args = parser.parse_args()
    for name in args.datasets.split(","):
        data = catalog.load_dataset(catalog.canonical_id(name))
        for seed in (int(s) for s in args.seeds.split(",")):
            result = measure(data, seed)
            print(f"{name} seed {seed}")
            for kind in ("two", "random", "split"):
                gain = np.asarray(result["gain"][kind])
                print(f"  {kind:6s} divergence {summary(result['divergence'][kind])}"
                      f" | gain max-side {summary(gain.max(axis=1))}"
                      f" | gain mean-side {summary(gain.mean(axis=1))}")
            k = int(np.unique(data.labels).size)
            pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
            for stat, value in (("divergence", np.asarray(result["divergence"]["two"])),
                                ("gain", np.asarray(result["gain"]["two"]).max(axis=1))):
                nearest = [min(v for (i, j), v in zip(pairs, value, strict=True) if c in (i, j))
                           for c in range(k)]
                print(f"  nearest other behaviour, {stat}: {np.round(nearest, 3).tolist()}")
            if args.out:
                with open(args.out, "a") as handle:
                    handle.write(json.dumps({"dataset": name, "seed": seed, **result}) + "\n")


if __name__ == "__main__":
    main()
