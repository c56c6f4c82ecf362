"""The two K-estimating methods' time as a ratio of behaviour-aware's, dataset by dataset, in
one run: issue 32's speed targets (behaviour-aware-refined at most 1.5x behaviour-aware,
pg-kmeans-refined at most 0.5x) on every standard dataset, not on one.

For each dataset (seed 0): behaviour-aware is timed, then the refinement alone on its labels
(behaviour-aware-refined's extraction is behaviour-aware's, with the same seed, so the whole
method's time is the sum, without running the extraction twice), then pg-kmeans-refined.
``--setting NAME=JSON`` (repeatable) times the refinement and pg-kmeans-refined under other
parameters on the same extraction, as ratios to the same behaviour-aware run, with K and ARI;
``--fast-under NAME`` times pg-kmeans-refined under that setting only, and ``--skip-fast`` not
at all (a setting that it does not read, such as the mixture's second cut, which it has off,
need not pay for it again).
One JSON line per dataset goes to ``--out`` as it finishes; the table is printed at the end.

Run: python perf/bench_refined_speed.py --standard --out runs/refined-speed.jsonl
     python perf/bench_refined_speed.py mbbench/ant/standard-mixed-v4 \
         --setting now='{}' --setting b128='{"refine_batch_size": 128}' --out runs/speed.jsonl
     python perf/bench_refined_speed.py --standard --setting first='{"mixture_second_cut": false}' \
         --setting second='{}' --skip-fast --out runs/speed.jsonl
"""

from __future__ import annotations

import argparse
import json
import re
import time
from pathlib import Path

import numpy as np

from mbbench import catalog, storage
from mbbench.atomic import write_text_atomic
from mbbench.evaluation.evaluate import measure
from mbbench.methods import make_method
from mbbench.metrics import adjusted_rand_index
from mbbench.tasks import TASKS

#: issue 32's targets, as ratios of behaviour-aware's time
REFINED_TARGET = 1.5
FAST_TARGET = 0.5
_STANDARD = re.compile(r"^mbbench/([^/]+)/standard-(mixed|imbalanced|noisy)-v(\d+)$")


def standard_datasets() -> list[str]:
    """The newest local version of every standard dataset of the MuJoCo and Adroit tasks."""
    newest: dict[tuple[str, str], tuple[int, str]] = {}
    for dataset_id in storage.list_datasets("mbbench/"):
        match = _STANDARD.match(dataset_id)
        if match and TASKS.get(match[1]) and TASKS[match[1]].domain in ("locomotion", "hand"):
            key, version = (match[1], match[2]), int(match[3])
            if version > newest.get(key, (-1, ""))[0]:
                newest[key] = (version, dataset_id)
    return [dataset_id for _, dataset_id in sorted(newest.values(), key=lambda v: v[1])]


def bench(dataset_id: str, settings: dict[str, dict], fast_under: set[str]) -> dict:
    """One dataset's row: behaviour-aware's time, and each setting's times, ratios, K, ARI
    (pg-kmeans-refined's under the settings of ``fast_under`` only)."""
    data = catalog.load_dataset(dataset_id)
    extraction = measure("behaviour-aware", data, seed=0)
    base_s = extraction.row.time_s
    row = {"dataset": dataset_id, "episodes": data.n_episodes,
           "behaviour_aware_s": round(base_s, 1)}
    for name, params in settings.items():
        start = time.perf_counter()
        labels = make_method("behaviour-aware-refined", params).continue_from_extraction(
            data, extraction.labels, seed=0)
        added = time.perf_counter() - start
        row[name] = {
            "refined_ratio": round((base_s + added) / base_s, 3), "refinement_s": round(added, 1),
            "refined_k": int(np.unique(labels).size),
            "refined_ari": round(adjusted_rand_index(data.labels, labels), 4)}
        if name in fast_under:
            fast = measure("pg-kmeans-refined", data, seed=0, params=params).row  # as base
            row[name].update({
                "fast_ratio": round(fast.time_s / base_s, 3), "fast_s": round(fast.time_s, 1),
                "fast_k": fast.k_estimated, "fast_ari": round(fast.ari_episode, 4)})
    return row


def table(rows: list[dict], settings: list[str]) -> str:
    """Markdown: one line per dataset and setting, then the worst ratio of each setting."""
    lines = ["| dataset | setting | behaviour-aware | refined (x) | K, ARI | "
             "pg-kmeans-refined (x) | K, ARI |", "|---|---|---|---|---|---|---|"]
    for row in rows:
        for name in settings:
            s = row[name]
            fast = (f"{s['fast_ratio']:.2f} | {s['fast_k']}, {s['fast_ari']:.3f}"
                    if "fast_ratio" in s else "— | —")
            lines.append(f"| {row['dataset']} | {name} | {row['behaviour_aware_s']} s | "
                         f"{s['refined_ratio']:.2f} | {s['refined_k']}, {s['refined_ari']:.3f} | "
                         f"{fast} |")
    for name in settings:
        worst = max(rows, key=lambda r: r[name]["refined_ratio"])
        met = sum(r[name]["refined_ratio"] <= REFINED_TARGET for r in rows)
        line = (f"\n{name}: refined at most {worst[name]['refined_ratio']:.2f}x "
                f"({worst['dataset']}), at most {REFINED_TARGET}x on {met} of {len(rows)}")
        timed = [r for r in rows if "fast_ratio" in r[name]]
        if timed:
            fast_worst = max(timed, key=lambda r: r[name]["fast_ratio"])
            fast_met = sum(r[name]["fast_ratio"] <= FAST_TARGET for r in timed)
            line += (f"; pg-kmeans-refined at most {fast_worst[name]['fast_ratio']:.2f}x "
                     f"({fast_worst['dataset']}), at most {FAST_TARGET}x on {fast_met} of "
                     f"{len(timed)}")
        lines.append(line)
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("datasets", nargs="?", default="", help="dataset ids, comma-separated")
    parser.add_argument("--standard", action="store_true",
                        help="every local standard dataset of the MuJoCo and Adroit tasks")
    parser.add_argument("--setting", action="append",
                        help="NAME=JSON parameters of both refined methods (repeatable; "
                             "default: one setting, the defaults)")
    parser.add_argument("--fast-under", action="append", metavar="NAME",
                        help="time pg-kmeans-refined under these settings only (repeatable; "
                             "default: every setting)")
    parser.add_argument("--skip-fast", action="store_true",
                        help="do not time pg-kmeans-refined")
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args()
    ids = (standard_datasets() if args.standard else []) + (
        catalog.resolve_many(args.datasets) if args.datasets else [])
    settings = {name: json.loads(params) for name, params in
                (item.split("=", 1) for item in (args.setting or ["defaults={}"]))}
    fast_under = set() if args.skip_fast else set(args.fast_under or settings)
    if not fast_under <= set(settings):
        parser.error(f"--fast-under names no setting: {sorted(fast_under - set(settings))}")
    done = [json.loads(line) for line in args.out.read_text().splitlines()] \
        if args.out.exists() else []
    finished = {row["dataset"] for row in done}  # a cut-off run resumes where it stopped
    for dataset_id in ids:
        if dataset_id not in finished:
            done.append(bench(dataset_id, settings, fast_under))
            print(json.dumps(done[-1]), flush=True)
            write_text_atomic(args.out, "".join(json.dumps(row) + "\n" for row in done))
    print(table([row for row in done if row["dataset"] in ids], list(settings)))


if __name__ == "__main__":
    main()
