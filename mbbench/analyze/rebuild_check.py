"""``mbbench analyze rebuild``: does the board hold on a rebuild of a dataset with other bytes?

A rebuild from the same zoo and recipe on a CPU whose kernels differ is fresh data nothing was
tuned on: same policies, seeds and recipe, other episodes. Every built-in method runs on the
rebuild's variants with its one setting (rows in their own store, resumable), and each
(method, variant)'s mean ARI is set beside the same method's board rows on the version the
rebuild rebuilds (found by that version's sha256). The outcome (mean and largest |ΔARI|,
whether each variant's top three stay the same) goes into the rebuild's manifest entry
(``board_check``), which the board's datasets table shows beside the rebuild, and into
``rebuild-check-<task>.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from mbbench import catalog
from mbbench.atomic import write_text_atomic
from mbbench.board.page import load_rows, split_stale
from mbbench.errors import MbbenchError
from mbbench.evaluation.clustering import run_clustering
from mbbench.evaluation.rows import ResultRow
from mbbench.generate import manifest
from mbbench.methods.registry import BUILTIN_METHODS

#: A method whose mean ARI moves by more than this on the rebuild is named in the summary.
NOTABLE_MOVE = 0.06


def _means(rows: Sequence[ResultRow], variant_of: dict[str, str]) -> pd.DataFrame:
    records = [{"method": r.method, "variant": variant_of[r.dataset_sha256], "ari": r.ari,
                "k": r.k_estimated} for r in rows
               if r.kind == "clustering" and r.ok and r.dataset_sha256 in variant_of]
    frame = pd.DataFrame(records, columns=["method", "variant", "ari", "k"])
    return frame.groupby(["method", "variant"]).agg(
        ari=("ari", "mean"), k=("k", lambda ks: "/".join(str(k) for k in sorted(set(ks)))),
        seeds=("ari", "size"))


def rebuild_check(rebuilds: Sequence[str], board_results: Sequence[str | Path],
                  results: str | Path, out: str | Path, seeds: int = 3, workers: int = 1,
                  max_memory_gb: float | None = None,
                  manifest_path: str | Path = "zoo/datasets.json",
                  methods: Sequence[str] = tuple(BUILTIN_METHODS), command: str = ""
                  ) -> pd.DataFrame:
    """Run ``methods`` on the rebuild ids (every variant of one task; a rebuild the board has
    adopted too), compare with the board's rows on the versions they rebuild, record the
    outcome; return the comparison table."""
    entries = manifest.read_manifest(manifest_path)
    ids = [catalog.canonical_id(i) for i in rebuilds]
    originals = {}
    for dataset_id in ids:
        entry = entries.get(dataset_id, {})
        original = entry.get("rebuild_of", entry.get("rebuilt_from"))  # adopted or not
        if original is None:
            raise MbbenchError(f"{dataset_id}: not a published rebuild in {manifest_path} "
                               "(record it with `mbbench generate ... --record-rebuild`)")
        originals[dataset_id] = original
    tasks = {entries[i].get("task") for i in ids}
    if len(tasks) != 1:
        raise MbbenchError(f"a rebuild check takes the variants of one task, got {tasks}")
    task = tasks.pop()
    rebuilt = run_clustering(list(methods), ids, list(range(seeds)), results=results,
                             workers=workers, max_memory_gb=max_memory_gb)
    ours = _means(rebuilt, {entries[i]["sha256"]: entries[i]["variant"] for i in ids})
    board, _ = split_stale(load_rows(board_results), entries)  # the current methods' rows
    published = _means(board, {entries[o]["sha256"]: entries[o]["variant"]
                               for o in originals.values()})
    table = published.merge(ours, left_index=True, right_index=True,
                            suffixes=("_published", "_rebuild"))
    if table.empty:
        raise MbbenchError(f"no board rows on {', '.join(sorted(set(originals.values())))} in "
                           f"{', '.join(map(str, board_results))} to compare with")
    table["delta"] = table["ari_rebuild"] - table["ari_published"]
    summary = _summary(table)
    for dataset_id in ids:
        manifest.update_manifest({dataset_id: {**entries[dataset_id],
                                               "board_check": summary}}, manifest_path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / f"rebuild-check-{task}.md",
                      _page(task, table.reset_index(), summary, ids, originals, command))
    return table.reset_index()


def _summary(table: pd.DataFrame) -> dict[str, Any]:
    moves = table["delta"].abs()
    worst = moves.idxmax()
    top3 = {}
    for variant in sorted({v for _, v in table.index}):
        part = table.xs(variant, level="variant")
        top3[variant] = (list(part["ari_published"].nlargest(3).index)
                         == list(part["ari_rebuild"].nlargest(3).index))
    return {"mean_abs_delta": round(float(moves.mean()), 4),
            "max_abs_delta": round(float(moves.max()), 4),
            "largest": f"{worst[0]} on {worst[1]}", "cells": int(len(table)),
            "notable": int((moves > NOTABLE_MOVE).sum()), "top3_same": top3}


def _page(task: str, table: pd.DataFrame, summary: dict[str, Any], ids: Sequence[str],
          originals: dict[str, str], command: str) -> str:
    lines = [f"# Does the {task} board hold on a rebuild of its datasets?", "",
             "A rebuild from the same zoo and recipe on a CPU whose torch kernels differ has "
             "other bytes: the episodes diverge from the first rounding difference in the "
             "policies' actions. It is fresh data nothing was tuned on, so it checks the board: "
             "every method with its one setting, on every variant of the rebuild, against the "
             "board's rows on the version it rebuilds.", ""]
    if command:
        lines += ["```bash", command, "```", ""]
    lines += ["| rebuild | of |", "|---|---|"] + [f"| `{i}` | `{originals[i]}` |" for i in ids]
    lines += ["", "Mean ARI over seeds (K found, over the seeds):", "",
              "| method | variant | published ARI (K) | rebuild ARI (K) | Δ |",
              "|---|---|---|---|---|"]
    for r in table.sort_values(["method", "variant"]).itertuples():
        lines.append(f"| {r.method} | {r.variant} | {r.ari_published:.3f} (K {r.k_published}) "
                     f"| {r.ari_rebuild:.3f} (K {r.k_rebuild}) | {r.delta:+.3f} |")
    same = ", ".join(f"{v} {'yes' if s else 'no'}" for v, s in summary["top3_same"].items())
    lines += ["", f"Mean |Δ| {summary['mean_abs_delta']:.3f} over {summary['cells']} "
              f"(method, variant) cells; largest {summary['max_abs_delta']:.3f} "
              f"({summary['largest']}); {summary['notable']} cell(s) move by more than "
              f"{NOTABLE_MOVE}. Same top three: {same}.", ""]
    return "\n".join(lines)
