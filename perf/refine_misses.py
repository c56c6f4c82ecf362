"""The diagnosis of every run where a K-estimating method missed K: for each current ok row
with K wrong, the extraction's K (behaviour-aware's row with the same seed, where the store has
one) and each cluster's episodes per true behaviour, so a merged pair of behaviours and a
behaviour cut into shards read at a glance.

Run: python perf/refine_misses.py leaderboard/results/fresh.jsonl [...] \
         [--method behaviour-aware-refined]
"""

from __future__ import annotations

import argparse

import numpy as np

from mbbench import catalog
from mbbench.evaluation.labels import LabelStore
from mbbench.evaluation.results import ResultStore, latest_rows
from mbbench.methods.registry import current_revision


def per_episode(labels: np.ndarray, data) -> np.ndarray:
    """Episode labels from episode- or transition-level ones (an episode's first step)."""
    return labels if labels.shape[0] == data.n_episodes else labels[data.episode_starts[:-1]]


def describe(labels: np.ndarray, truth: np.ndarray, n_behaviours: int) -> str:
    """``{b0:40} {b2:9,b4:1} ...``: each cluster's episodes per true behaviour."""
    clusters = []
    for cluster in np.unique(labels):
        counts = np.bincount(truth[labels == cluster], minlength=n_behaviours)
        clusters.append("{" + ",".join(f"b{b}:{n}" for b, n in enumerate(counts) if n) + "}")
    return " ".join(clusters)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="+")
    parser.add_argument("--method", default="behaviour-aware-refined")
    args = parser.parse_args()
    revision = current_revision(args.method)
    for path in args.results:
        rows = latest_rows(ResultStore(path).read())
        labels = LabelStore(path)
        extraction = {(r.dataset, r.seed): r.k_estimated for r in rows
                      if r.ok and r.method == "behaviour-aware"}
        for row in rows:
            if not (row.ok and row.method == args.method and row.method_revision == revision
                    and row.k_estimated != row.k_true):
                continue
            data = catalog.load_dataset(row.dataset)
            truth = per_episode(data.labels, data)
            found = per_episode(labels.load(row), data)
            print(f"{row.dataset} seed {row.seed}: K {row.k_estimated} (ARI {row.ari:.3f}), "
                  f"extraction K {extraction.get((row.dataset, row.seed), '?')}, episodes "
                  f"per behaviour {np.bincount(truth).tolist()}\n  "
                  + describe(found, truth, data.n_behaviours))


if __name__ == "__main__":
    main()
