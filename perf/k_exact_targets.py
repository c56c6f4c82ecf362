"""The K-estimating methods against the refinement's targets (issue: K exact on every dataset):
per suite (the board's tables, other builds of its datasets, the fresh suite, the toy) and method,
the share of runs with K exact, the mean ARI of each variant, and the largest amount by which a
dataset's mean ARI falls under behaviour-aware's on the same dataset. Only current rows count
(the board's own staleness rules), so a method's rows from before a settings change are left
out, not mixed in.

Run: python perf/k_exact_targets.py leaderboard/results/*.jsonl [--methods M1,M2]
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np

from mbbench.board.markdown import table
from mbbench.board.page import load_rows, split_stale
from mbbench.generate.manifest import other_build_shas, read_manifest

BASELINE = "behaviour-aware"
VARIANTS = ("mixed", "imbalanced", "noisy")


def suite(row, other_builds: set[str]) -> str:
    """Which part of the board a clustering row belongs to."""
    if row.task == "toy":
        return "toy"
    if row.preset == "fresh":
        return "fresh"
    return "other builds" if row.dataset_sha256 in other_builds else "board"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("results", nargs="+")
    parser.add_argument("--methods", default="behaviour-aware,behaviour-aware-refined,"
                                              "pg-kmeans-refined")
    parser.add_argument("--manifest", default="zoo/datasets.json")
    args = parser.parse_args()
    entries = read_manifest(args.manifest)
    rows, _ = split_stale(load_rows(args.results), entries)
    others = other_build_shas(entries)
    methods = args.methods.split(",")
    # (suite, method, dataset) -> [(k exact, ari)]
    runs: dict[tuple, list[tuple[bool, float]]] = defaultdict(list)
    variant_of = {}
    for row in rows:
        if row.kind != "clustering" or row.status != "ok" or row.method not in methods:
            continue
        key = (suite(row, others), row.method, row.dataset)
        runs[key].append((row.k_estimated == row.k_true, row.ari))
        variant_of[row.dataset] = row.variant
    body = []
    for name in ("board", "other builds", "fresh", "toy"):
        for method in methods:
            mine = {d: v for (s, m, d), v in runs.items() if s == name and m == method}
            if not mine:
                continue
            flat = [run for value in mine.values() for run in value]
            per_variant = []
            for variant in VARIANTS:
                aris = [a for d, v in mine.items() if variant_of[d] == variant for _, a in v]
                per_variant.append(f"{np.mean(aris):.3f} ({len(aris)})" if aris else "—")
            gaps = [np.mean([a for _, a in runs[(name, BASELINE, d)]]) - np.mean([a for _, a in v])
                    for d, v in mine.items() if (name, BASELINE, d) in runs]
            worst = f"{max(gaps):+.3f}" if gaps and method != BASELINE else "—"
            body.append([name, method, f"{sum(k for k, _ in flat)}/{len(flat)}",
                         f"{np.mean([k for k, _ in flat]):.0%}", *per_variant, worst])
    print("\n".join(table(["suite", "method", "K exact", "share", *(f"ARI {v} (runs)"
                                                                    for v in VARIANTS),
                           f"largest dataset-mean gap under {BASELINE}"], body)))


if __name__ == "__main__":
    main()
