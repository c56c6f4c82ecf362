"""Gradient steps per second of each downstream algorithm, torch backend against d3rlpy, in one
run on one dataset (both on one thread), reported as the ratio torch / d3rlpy.

Run: python perf/bench_downstream.py [--dataset mbbench/hopper/standard-mixed-v0]
     [--steps 500] [--algos bc,crr,td3bc,iql]
(default dataset: the tiered toy, which needs nothing generated).
"""

from __future__ import annotations

import argparse
import time

import torch

from mbbench.catalog import load_dataset
from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.offline_rl.algorithms import ALGORITHMS
from mbbench.offline_rl.batches import Transitions
from mbbench.offline_rl.d3rlpy_backend import train_d3rlpy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dataset", help="dataset id (default: the tiered toy)")
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--algos", default="bc,crr,td3bc,iql")
    args = parser.parse_args()
    torch.set_num_threads(1)
    data = (load_dataset(args.dataset) if args.dataset
            else make_toy_dataset(ToyConfig(layout="tiered", separation=0.5)))
    transitions = Transitions.of_episodes(data)
    print(f"{args.dataset or 'tiered toy'}: {data.n_transitions} transitions, "
          f"{args.steps} gradient steps each, one thread")
    print(f"{'algorithm':<10} {'torch steps/s':>14} {'d3rlpy steps/s':>15} {'ratio':>6}")
    for name in args.algos.split(","):
        start = time.perf_counter()
        ALGORITHMS[name].train(transitions, args.steps, seed=0)
        ours = args.steps / (time.perf_counter() - start)
        start = time.perf_counter()
        train_d3rlpy(name, data, None, args.steps, seed=0)
        theirs = args.steps / (time.perf_counter() - start)
        print(f"{name:<10} {ours:>14.0f} {theirs:>15.0f} {ours / theirs:>5.1f}x")


if __name__ == "__main__":
    main()
