"""behaviour-aware-refined with another split proposal, on the stored extractions: the
refinement's TAAT 2-means (the first cut of every proposed split) replaced by a two-component
Gaussian mixture with diagonal covariances, the BIC mixture of ``gmm-bic-taat`` at K 2. An
experiment, not a setting of the method: it patches ``Refinement._two_way_taat`` in this process
only, drawing its seed from the refinement's stream as the 2-means does, so everything else in
a run is as in the method. One JSON line per (dataset, seed) to ``--out``, with K and episode ARI
of the store's current behaviour-aware-refined row beside the patched run's.

Why: on TriFinger a 2-means of TAATs cuts a cluster of both behaviours across them (the Lift
pair's noisy seed 1: 29 + 33, held-out divergence 0.034, refused), while the diagonal mixture
separates the two pinches on every Lift pair variant (gmm-bic-taat: ARI 1.000); see
docs/refinement.md, "A mixture as the split's first cut".

Run: python perf/refine_split_proposal.py ID[,ID2] --seeds 0,1,2 --results STORE --out F.jsonl
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from refine_before_after import score, stored_extractions

from mbbench import catalog
from mbbench.atomic import write_text_atomic
from mbbench.evaluation.clustering import dataset_sha256
from mbbench.evaluation.results import ResultStore, latest_rows
from mbbench.methods import make_method
from mbbench.methods.blocks.refinement import Refinement


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("datasets", help="dataset ids, comma-separated")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--results", required=True, type=Path,
                        help="the store with the extractions and the current refined rows")
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args()
    stored = stored_extractions(args.results)
    current = {(r.dataset, r.seed): r for r in latest_rows(ResultStore(args.results).read())
               if r.kind == "clustering" and r.method == "behaviour-aware-refined"}
    Refinement._two_way_taat = Refinement._two_way_mixture  # the second cut's, as the first
    # the mixture as the only cut: the experiment before the second cut (revision 4)
    method = make_method("behaviour-aware-refined", {"mixture_second_cut": False})
    lines = args.out.read_text().splitlines() if args.out.exists() else []
    for dataset_id in args.datasets.split(","):
        data = catalog.load_dataset(dataset_id)
        for seed in (int(s) for s in args.seeds.split(",")):
            found = stored[0].find(method, dataset_id, dataset_sha256(dataset_id), seed)
            if found is None:
                print(f"{dataset_id} seed {seed}: no stored extraction, skipped")
                continue
            row = current.get((dataset_id, seed))
            line = {"dataset": dataset_id, "seed": seed,
                    "stored": None if row is None else {"k": row.k_estimated,
                                                        "ari": round(row.ari_episode, 4)},
                    "mixture": score(data.labels, method.continue_from_extraction(
                        data, found.labels, seed))}
            print(json.dumps(line), flush=True)
            lines.append(json.dumps(line))
            write_text_atomic(args.out, "\n".join(lines) + "\n")  # a cut-off run keeps its rows


if __name__ == "__main__":
    main()
