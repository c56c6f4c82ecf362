"""Load and reduction speed of `Trajectories` on a 1M-transition, 100-dim dataset.

Reported as ratios against baselines measured in the same run:
  * Minari load vs reading the same arrays from an uncompressed .npz (raw disk + numpy);
  * per-episode means (np.add.reduceat) vs one np.mean over all rows (a single pass).

Run: python perf/bench_data.py [--transitions 1000000] [--obs-dim 100]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np


def timed(fn, repeat=3):
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--transitions", type=int, default=1_000_000)
    parser.add_argument("--obs-dim", type=int, default=100)
    parser.add_argument("--act-dim", type=int, default=20)
    parser.add_argument("--episode-length", type=int, default=1000)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as root:
        os.environ["MINARI_DATASETS_PATH"] = root
        from mbbench import storage
        from mbbench.data import Trajectories

        rng = np.random.default_rng(0)
        n, length = args.transitions, args.episode_length
        states = rng.standard_normal((n + n // length, args.obs_dim), dtype=np.float32)
        episode = np.repeat(np.arange(n // length), length)
        rows = np.arange(n) + episode  # each episode has length + 1 observations
        ends = np.zeros(n, dtype=bool)
        ends[length - 1 :: length] = True
        data = Trajectories(
            observations=states[rows],
            actions=rng.uniform(-1, 1, (n, args.act_dim)).astype(np.float32),
            rewards=rng.standard_normal(n, dtype=np.float32),
            next_observations=states[rows + 1],
            terminations=np.zeros(n, dtype=bool),
            truncations=ends,
            episode_starts=np.arange(0, n + 1, length, dtype=np.int64),
            labels=np.arange(n // length, dtype=np.int64) % 6,
        )
        start = time.perf_counter()
        storage.save_dataset(data, "bench/data/big-v0")
        save_s = time.perf_counter() - start
        npz = os.path.join(root, "raw.npz")
        np.savez(npz, **{k: getattr(data, k) for k in ("observations", "actions", "rewards",
                                                       "next_observations")})
        load_s, loaded = timed(lambda: storage.load_dataset("bench/data/big-v0"), repeat=2)
        raw_s, _ = timed(lambda: {k: v for k, v in np.load(npz).items()}, repeat=2)
        mean_s, _ = timed(lambda: loaded.episode_mean(loaded.observations))
        flat_s, _ = timed(lambda: loaded.observations.mean(axis=0, dtype=np.float64))
        sha_s, _ = timed(loaded.sha256, repeat=1)

    print(f"dataset: {n:,} transitions, obs {args.obs_dim}-d, act {args.act_dim}-d, "
          f"{n // length} episodes")
    print(f"save to Minari             {save_s:7.2f} s")
    print(f"load from Minari           {load_s:7.2f} s   ({load_s / raw_s:.1f}x raw .npz read "
          f"of {raw_s:.2f} s)")
    print(f"per-episode means (obs)    {mean_s:7.3f} s   ({mean_s / flat_s:.1f}x one np.mean "
          f"pass of {flat_s:.3f} s)")
    print(f"sha256 of all arrays       {sha_s:7.2f} s")


if __name__ == "__main__":
    main()
