"""A refinement setting against another on the same extraction: before / after tables for
``behaviour-aware-refined`` at a fraction of two full runs' cost.

The refined method's extraction is behaviour-aware's, with the same seed, so it runs once per
(dataset, seed); its labels are cached as ``.npy`` under ``--cache`` (no pickle). Then the
refinement runs on them under each setting, timed, and one JSON line per (dataset, seed) goes to
``--out`` with K and episode-level ARI of the extraction and of every setting, and each
setting's time beside the extraction's. ``--extractions-from RESULTS`` takes the extraction from
a results store's behaviour-aware rows instead (their stored labels; the refined method's
extraction is the same), so a campaign already run costs no extraction. ``--stream-offset N``
refines with seed + N on the extraction of the seed: the same data, extraction and settings
under another random stream of the refinement, the noise floor of any before / after table.

Run: python perf/refine_before_after.py ID[,ID2] --seeds 0,1 --out runs/refine.jsonl \
         --setting before='{"support_weighted": false}' --setting after='{}'
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mbbench import catalog
from mbbench.atomic import atomic_path, write_text_atomic
from mbbench.evaluation.clustering import dataset_sha256
from mbbench.evaluation.extractions import ExtractionIndex
from mbbench.evaluation.labels import LabelStore
from mbbench.evaluation.results import ResultStore
from mbbench.methods import make_method
from mbbench.metrics import adjusted_rand_index


def stored_extractions(results: Path | None) -> list[ExtractionIndex]:
    """The rows of ``results`` that behaviour-aware-refined continues from (none without a
    store): the same matching as ``mbbench run --reuse-extractions``."""
    if results is None:
        return []
    return [ExtractionIndex(ResultStore(results).read(), LabelStore(results))]


def extraction(dataset_id: str, data, seed: int, cache: Path,
               stored: list[ExtractionIndex]) -> tuple[np.ndarray, float | None]:
    """behaviour-aware's labels for ``seed`` (stored or cached) and its time when run now."""
    refined = make_method("behaviour-aware-refined")
    for index in stored:
        found = index.find(refined, dataset_id, dataset_sha256(dataset_id), seed)
        if found is not None:
            return found.labels, None
    path = cache / f"{dataset_id.replace('/', '_')}-seed{seed}.npy"
    if path.exists():
        return np.load(path, allow_pickle=False), None
    start = time.perf_counter()
    labels = make_method("behaviour-aware").fit_predict(data, seed=seed)
    took = time.perf_counter() - start
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.save(handle, labels, allow_pickle=False)
    return labels, took


def score(truth: np.ndarray, labels: np.ndarray) -> dict:
    """K and episode-level ARI."""
    return {"k": int(np.unique(labels).size), "ari": round(adjusted_rand_index(truth, labels), 4)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("datasets", help="dataset ids, comma-separated")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--setting", action="append", required=True,
                        help="NAME=JSON params of behaviour-aware-refined (repeatable)")
    parser.add_argument("--cache", default="runs/refine-extractions", type=Path)
    parser.add_argument("--extractions-from", type=Path, metavar="RESULTS",
                        help="take behaviour-aware's stored labels from this results store")
    parser.add_argument("--stream-offset", type=int, default=0, metavar="N",
                        help="refine with seed + N (the extraction stays the seed's)")
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args()
    stored = stored_extractions(args.extractions_from)
    settings = dict(item.split("=", 1) for item in args.setting)
    lines = args.out.read_text().splitlines() if args.out.exists() else []
    for dataset_id in args.datasets.split(","):
        data = catalog.load_dataset(dataset_id)
        for seed in (int(s) for s in args.seeds.split(",")):
            extracted, took = extraction(dataset_id, data, seed, args.cache, stored)
            row = {"dataset": dataset_id, "seed": seed, "stream_offset": args.stream_offset,
                   "extraction": score(data.labels, extracted),
                   "extraction_s": None if took is None else round(took, 1)}
            for name, params in settings.items():
                method = make_method("behaviour-aware-refined", json.loads(params))
                start = time.perf_counter()
                labels = method.continue_from_extraction(data, extracted,
                                                         seed + args.stream_offset)
                row[name] = {**score(data.labels, labels),
                             "s": round(time.perf_counter() - start, 1)}
            print(json.dumps(row), flush=True)
            lines.append(json.dumps(row))
            write_text_atomic(args.out, "\n".join(lines) + "\n")  # a cut-off run keeps its rows


if __name__ == "__main__":
    main()
