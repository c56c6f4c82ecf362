"""Evaluator overhead per (method, dataset): evaluate() minus the bare fit_predict call.

The overhead is validation, scoring (ARI over transitions, episode ARI, NMI), hashing,
read-only guarding, memory and time bookkeeping. Reported as a ratio to the method's own time
measured in the same run.

Run: python perf/bench_evaluator.py [--episodes-per-behaviour 40 300]
"""

from __future__ import annotations

import argparse
import time
from functools import partial

from mbbench.evaluation.evaluate import evaluate
from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.methods import make_method


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes-per-behaviour", type=int, nargs="+", default=[40, 400])
    parser.add_argument("--methods", nargs="+", default=["kmeans-taat", "gmm-bic-taat",
                                                         "kmeans-actions"])
    args = parser.parse_args()
    print(f"{'method':<16} {'transitions':>11} {'fit_predict s':>13} {'evaluate s':>10} "
          f"{'overhead s':>10} {'overhead/method':>15}")
    for per in args.episodes_per_behaviour:
        data = make_toy_dataset(ToyConfig(episodes_per_behaviour=per))
        for name in args.methods:
            method = make_method(name)
            k = data.n_behaviours if method.needs_k else None
            bare = best_of(partial(method.fit_predict, data, n_clusters=k, seed=0))
            full = best_of(partial(evaluate, name, data, seed=0))
            overhead = max(full - bare, 0.0)
            print(f"{name:<16} {data.n_transitions:>11,} {bare:>13.3f} {full:>10.3f} "
                  f"{overhead:>10.3f} {overhead / bare:>15.2f}")


if __name__ == "__main__":
    main()
