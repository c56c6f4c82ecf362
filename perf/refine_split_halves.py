"""The split's halves on small datasets: the refinement with halves of at least 20 trajectories
(before), with ``min(split_min, cluster minimum)`` (the method now), and with the small-cluster
minimum lowered too (refused), on the same extraction. Writes one JSON line per (dataset, seed)
with [K, episode-level ARI, seconds] per setting (docs/refinement.md, "A split's halves on a
small dataset"). Extractions come from the fresh suite's and the toy's stored behaviour-aware
rows, or are run and cached as ``.npy`` (no pickle); one of a single cluster restarts from TAAT
k-means, as the method does.

Run: python perf/refine_split_halves.py mbbench/pen/fresh-imbalanced-v0,toy --out F.jsonl
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch
from refine_before_after import extraction, stored_extractions

from mbbench import catalog
from mbbench.atomic import write_text_atomic
from mbbench.methods import make_method
from mbbench.methods.blocks.refinement import Refinement, RefineSettings
from mbbench.metrics import adjusted_rand_index

STORES = ("leaderboard/results/fresh.jsonl", "leaderboard/results/toy.jsonl")


def settings_compared(now: RefineSettings) -> dict[str, RefineSettings]:
    """Before, now, and now with the small-cluster minimum at half the halves' minimum."""
    return {"before": dataclasses.replace(now, split_min=int(2 * now.judge_min)),
            "now": now,
            "small_minimum_too": dataclasses.replace(now, judge_min=now.split_min / 2)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("datasets", help="dataset ids, comma-separated")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--cache", default="runs/refine-extractions", type=Path)
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args()
    stored = [index for store in STORES for index in stored_extractions(Path(store))]
    method = make_method("behaviour-aware-refined")
    lines = args.out.read_text().splitlines() if args.out.exists() else []
    for dataset_id in args.datasets.split(","):
        data = catalog.load_dataset(dataset_id)
        for seed in (int(s) for s in args.seeds.split(",")):
            first, _ = extraction(dataset_id, data, seed, args.cache, stored)
            if np.unique(first).size == 1:
                first = method.taat_start(data, seed)
            row = {"dataset": dataset_id, "seed": seed, "trajectories": data.n_episodes}
            for name, settings in settings_compared(method.settings(data.n_episodes)).items():
                rng = np.random.default_rng([seed, 1])  # the method's own refinement stream
                generator = torch.Generator().manual_seed(int(rng.integers(2**62)))
                start = time.perf_counter()
                labels = Refinement(data, settings, rng, generator).run(
                    np.asarray(first, dtype=np.int64))
                row[name] = [int(np.unique(labels).size),
                             round(adjusted_rand_index(data.labels, labels), 3),
                             round(time.perf_counter() - start, 1)]
            print(json.dumps(row), flush=True)
            lines.append(json.dumps(row))
            write_text_atomic(args.out, "\n".join(lines) + "\n")  # a cut-off run keeps its rows


if __name__ == "__main__":
    main()
