"""Parity of the two downstream backends: the lean torch loops against d3rlpy 2.8.0, same rows,
budget, defaults and online evaluation, on Multi (the whole dataset) and on one expert
behaviour's data, per algorithm; scores on the dataset's tier scale, mean +- std over seeds.
They agree when the difference of the means is within the larger of the two seed spreads.

Run: python perf/parity_downstream.py [--dataset mbbench/hopper/standard-mixed-v1]
     [--steps 5000] [--seeds 3] [--eval-episodes 20] [--algos bc,crr,td3bc,iql]
     [--data multi,expert]
(about 30 minutes on one core for the defaults on Hopper).
"""

from __future__ import annotations

import argparse

import numpy as np

from mbbench.catalog import load_dataset
from mbbench.evaluation.downstream import dataset_task
from mbbench.evaluation.scores import tier_scale
from mbbench.offline_rl.policy import TrainingSpec, train_and_evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dataset", default="toy-tiered")
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--algos", default="bc,crr,td3bc,iql")
    parser.add_argument("--data", default="multi,expert",
                        help="which training sets: the whole dataset, one expert behaviour")
    args = parser.parse_args()
    data = load_dataset(args.dataset)
    task, scale = dataset_task(data), tier_scale(data)
    expert = next(label for label, p in enumerate(data.metadata["policies"])
                  if p.get("tier") == "expert")
    known = {"multi": ("Multi", np.arange(data.n_transitions)),
             "expert": (f"behaviour {expert} (expert)",
                        np.flatnonzero(data.broadcast(data.labels) == expert))}
    sets = dict(known[key] for key in args.data.split(","))
    print(f"{args.dataset}: {args.steps} steps, {args.seeds} seeds, "
          f"{args.eval_episodes} evaluation episodes; tier-scale scores")
    print(f"{'algorithm':<8} {'data':<22} {'torch':>15} {'d3rlpy':>15}  agree")
    for algorithm in args.algos.split(","):
        for name, rows in sets.items():
            scores = {}
            for backend in ("torch", "d3rlpy"):
                spec = TrainingSpec(algorithm, args.steps, eval_episodes=args.eval_episodes,
                                    backend=backend)
                scores[backend] = np.array([
                    scale.normalise(train_and_evaluate(task, data, rows, spec, seed)[-1]
                                    ["return_mean"]) for seed in range(args.seeds)])
            ours, theirs = scores["torch"], scores["d3rlpy"]
            agree = abs(ours.mean() - theirs.mean()) <= max(ours.std(), theirs.std())
            print(f"{algorithm:<8} {name:<22} {ours.mean():7.3f} +- {ours.std():5.3f} "
                  f"{theirs.mean():7.3f} +- {theirs.std():5.3f}  {'yes' if agree else 'no':<5} "
                  f"per seed {np.round(ours, 3).tolist()} / {np.round(theirs, 3).tolist()}",
                  flush=True)


if __name__ == "__main__":
    main()
