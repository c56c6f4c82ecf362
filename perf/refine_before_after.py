"""A refinement setting against another on the same extraction: before / after tables for
``behaviour-aware-refined`` at a fraction of two full runs' cost.

The refined method's extraction is behaviour-aware's, with the same seed, so it runs once per
(dataset, seed); its labels are cached as ``.npy`` under ``--cache`` (no pickle). Then the
refinement runs on them under each setting, timed, and one JSON line per (dataset, seed, stream)
goes to ``--out`` with the true K, K and episode-level ARI of the extraction and of every
setting, and each setting's time beside the extraction's. ``--extractions-from RESULTS``
(repeatable) takes the extraction from a results store's behaviour-aware rows instead (their
stored labels; the refined method's extraction is the same), so a campaign already run costs no
extraction.

``--stream-offset N[,N2]`` refines with seed + N on the extraction of the seed: the same data,
extraction and settings under another random stream of the refinement. On the runs where the
refinement's choices decide, the stream alone moves K exact by several runs in 45
(docs/refinement.md), so a change is judged on several streams: ``--hard`` takes those runs
(:data:`HARD_DATASETS`, seeds 0-2), and the table printed at the end gives every setting's K
exact and mean ARI stream by stream, their mean, and the runs that find K on every stream.
A run cut off resumes: rows already in ``--out`` are kept and not run again.

Run: python perf/refine_before_after.py ID[,ID2] --seeds 0,1 --out runs/refine.jsonl \
         --setting before='{"support_weighted": false}' --setting after='{}'
     python perf/refine_before_after.py --hard --stream-offset 0,100,200 \
         --extractions-from leaderboard/results/fresh.jsonl ... --setting now='{}' --out F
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


#: the runs where the refinement's own choices decide K (revision 4's second cut decides on
#: them, docs/refinement.md): both TriFinger pairs, Push's fresh data, and the fresh imbalanced
#: data of four tasks beside Ant's fresh mixed and standard imbalanced data; seeds 0-2
HARD_DATASETS = tuple(
    [f"mbbench/trifinger-{task}/pair-{variant}-v{version}"
     for task, version in (("push", 1), ("lift", 0))
     for variant in ("mixed", "imbalanced", "noisy")]
    + [f"mbbench/trifinger-push/fresh-{variant}-v0" for variant in ("mixed", "imbalanced", "noisy")]
    + [f"mbbench/{task}/fresh-imbalanced-v0" for task in ("ant", "humanoid", "halfcheetah",
                                                          "hammer")]
    + ["mbbench/ant/fresh-mixed-v0", "mbbench/ant/standard-imbalanced-v4"])


def stream_table(rows: list[dict], settings: list[str]) -> str:
    """Markdown: every setting's K exact and mean ARI on each refinement stream, the mean K
    exact over the streams, and the runs that find K on every stream."""
    offsets = sorted({row["stream_offset"] for row in rows})
    lines = ["| setting | " + " | ".join(f"stream +{o}" for o in offsets)
             + " | mean K exact | K on every stream |", "|---" * (len(offsets) + 3) + "|"]
    for name in settings:
        cells, exact, runs = [], [], {}
        for offset in offsets:
            done = [r for r in rows if r["stream_offset"] == offset and name in r]
            hits = [r[name]["k"] == r["k_true"] for r in done]
            exact.append(sum(hits))
            for r, hit in zip(done, hits, strict=True):
                runs.setdefault((r["dataset"], r["seed"]), []).append(hit)
            ari = np.mean([r[name]["ari"] for r in done]) if done else float("nan")
            cells.append(f"{sum(hits)} / {len(done)}, ARI {ari:.3f}")
        always = sum(len(hits) == len(offsets) and all(hits) for hits in runs.values())
        lines.append(f"| {name} | " + " | ".join(cells)
                     + f" | {np.mean(exact):.1f} | {always} / {len(runs)} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("datasets", nargs="?", default="", help="dataset ids, comma-separated")
    parser.add_argument("--hard", action="store_true",
                        help="add the runs where the refinement's choices decide (seeds 0-2)")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--setting", action="append", required=True,
                        help="NAME=JSON params of behaviour-aware-refined (repeatable)")
    parser.add_argument("--cache", default="runs/refine-extractions", type=Path)
    parser.add_argument("--extractions-from", type=Path, metavar="RESULTS", action="append",
                        default=[], help="take behaviour-aware's stored labels from this "
                        "results store (repeatable)")
    parser.add_argument("--stream-offset", default="0", metavar="N[,N2]",
                        help="refine with seed + N (the extraction stays the seed's)")
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args()
    stored = [index for store in args.extractions_from for index in stored_extractions(store)]
    settings = dict(item.split("=", 1) for item in args.setting)
    runs = [(d, int(s)) for d in filter(None, args.datasets.split(","))
            for s in args.seeds.split(",")]
    runs += [(d, s) for d in HARD_DATASETS for s in (0, 1, 2)] if args.hard else []
    runs = list(dict.fromkeys(runs))
    offsets = [int(o) for o in args.stream_offset.split(",")]
    rows = ([json.loads(line) for line in args.out.read_text().splitlines()]
            if args.out.exists() else [])
    done = {(r["dataset"], r["seed"], r.get("stream_offset", 0)) for r in rows}
    todo = [(d, s, o) for d, s in runs for o in offsets if (d, s, o) not in done]
    for dataset_id in dict.fromkeys(d for d, _, _ in todo):
        data = catalog.load_dataset(dataset_id)
        for seed in dict.fromkeys(s for d, s, _ in todo if d == dataset_id):
            # one extraction per (dataset, seed), refined under every stream still to run
            extracted, took = extraction(dataset_id, data, seed, args.cache, stored)
            first = {"dataset": dataset_id, "seed": seed,
                     "k_true": int(np.unique(data.labels).size),
                     "extraction": score(data.labels, extracted),
                     "extraction_s": None if took is None else round(took, 1)}
            for offset in (o for d, s, o in todo if (d, s) == (dataset_id, seed)):
                row = {**first, "stream_offset": offset}
                for name, params in settings.items():
                    method = make_method("behaviour-aware-refined", json.loads(params))
                    start = time.perf_counter()
                    labels = method.continue_from_extraction(data, extracted, seed + offset)
                    row[name] = {**score(data.labels, labels),
                                 "s": round(time.perf_counter() - start, 1)}
                print(json.dumps(row), flush=True)
                rows.append(row)
                write_text_atomic(args.out, "".join(json.dumps(r) + "\n" for r in rows))
    print(stream_table([r for r in rows if "k_true" in r and "stream_offset" in r],
                       list(settings)))


if __name__ == "__main__":
    main()
