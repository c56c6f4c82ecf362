"""Speed and memory of the behaviour-aware clustering, and what its shortcuts cost in ARI.

1. Monte-Carlo search, z = 10^6 subsets of g = 6 over 3,000 TAATs (target: <= 2 s on 2 cores);
   baseline in the same run: the same search scored without the precomputed distance matrix.
2. A full run on a 600k-transition, 6-behaviour toy dataset (target: <= 3 min, < 4 GB), with
   the shortcuts on (64 sampled steps per trajectory, warm-started classifiers) and off (every
   step scored, a fresh classifier every round); baseline: kmeans-taat in the same run.
3. pg-kmeans (given K) on the same data, as a ratio to behaviour-aware's time in the same run
   (target: <= 5 minutes per standard dataset).
4. behaviour-aware-refined: the same extraction plus the refinement; the refinement alone,
   timed on the extraction's labels, as a share of behaviour-aware's time in the same run
   (target: <= 50%), and the whole method's peak memory (target: < 4 GB extra on Humanoid).
5. pg-kmeans-refined (estimates K), as a ratio to behaviour-aware's time in the same run
   (target: <= 0.5x).

Run: python perf/bench_behaviour_aware.py [--episodes-per-behaviour 1000] [--skip-off]
     [--dataset ID]   (a local dataset instead of the toy, e.g. mbbench/humanoid/standard-mixed-v0)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mbbench import catalog
from mbbench.evaluation.evaluate import evaluate, measure
from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.methods import make_method
from mbbench.methods.behaviour_aware import seed_set as seed_module


def bench_mcs(n: int = 3000, dims: int = 20) -> None:
    points = np.random.default_rng(0).standard_normal((n, dims)).astype(np.float32)
    start = time.perf_counter()
    seed_module.monte_carlo_search(points, np.random.default_rng(1), z=1_000_000, g=6)
    matrix_s = time.perf_counter() - start
    limit = seed_module.MATRIX_LIMIT
    seed_module.MATRIX_LIMIT = 0
    try:
        start = time.perf_counter()
        seed_module.monte_carlo_search(points, np.random.default_rng(1), z=1_000_000, g=6)
        chunked_s = time.perf_counter() - start
    finally:
        seed_module.MATRIX_LIMIT = limit
    print(f"MCS z=1e6 g=6 over {n} TAATs: {matrix_s:.2f} s "
          f"(without the distance matrix: {chunked_s:.2f} s, ratio {matrix_s / chunked_s:.2f})")


def bench_full(data, skip_off: bool) -> None:
    print(f"dataset: {data.metadata.get('id', 'toy')}, {data.n_transitions:,} transitions, "
          f"{data.n_episodes} episodes, {data.n_behaviours} behaviours")
    base = evaluate("kmeans-taat", data)
    print(f"  kmeans-taat (baseline)    ARI {base.ari:.3f}  {base.time_s:7.1f} s")
    settings = [("shortcuts on", {})]
    if not skip_off:
        settings.append(("shortcuts off", {"steps_per_trajectory": 0, "warm_start": False}))
    reference = extracted = None
    for label, params in settings:
        outcome = measure("behaviour-aware", data, params=params)
        row = outcome.row
        if reference is None:
            reference, extracted = row, outcome.labels
        print(f"  behaviour-aware, {label:<13} ARI {row.ari:.3f}  K {row.k_estimated}  "
              f"{row.time_s:7.1f} s ({row.time_s / base.time_s:.0f}x kmeans-taat)  "
              f"peak +{row.peak_memory_mb:.0f} MB")
    row = evaluate("pg-kmeans", data)
    print(f"  pg-kmeans (given K)       ARI {row.ari:.3f}  {row.time_s:7.1f} s "
          f"({row.time_s / reference.time_s:.2f}x behaviour-aware)  "
          f"peak +{row.peak_memory_mb:.0f} MB")
    row = evaluate("behaviour-aware-refined", data)
    # the refinement alone, on the extraction's labels above (the refined method's extraction
    # is the same): its added time exactly, without the extraction's run-to-run jitter
    start = time.perf_counter()
    make_method("behaviour-aware-refined").continue_from_extraction(data, extracted, seed=0)
    added = time.perf_counter() - start
    print(f"  behaviour-aware-refined   ARI {row.ari:.3f}  K {row.k_estimated}  "
          f"{row.time_s:7.1f} s (refinement alone +{added:.1f} s = "
          f"{added / reference.time_s:.0%} of behaviour-aware)  "
          f"peak +{row.peak_memory_mb:.0f} MB")
    row = evaluate("pg-kmeans-refined", data)
    print(f"  pg-kmeans-refined         ARI {row.ari:.3f}  K {row.k_estimated}  "
          f"{row.time_s:7.1f} s ({row.time_s / reference.time_s:.2f}x behaviour-aware)  "
          f"peak +{row.peak_memory_mb:.0f} MB")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes-per-behaviour", type=int, default=1000)
    parser.add_argument("--skip-off", action="store_true", help="only the default settings")
    parser.add_argument("--dataset", help="a local dataset id instead of the toy")
    args = parser.parse_args()
    bench_mcs()
    data = (catalog.load_dataset(args.dataset) if args.dataset else
            make_toy_dataset(ToyConfig(episodes_per_behaviour=args.episodes_per_behaviour)))
    bench_full(data, args.skip_off)


if __name__ == "__main__":
    main()
