"""`mbbench rescore`: recompute every row's scores from its stored labels, without clustering.

It proves that a published row follows from what the method returned (the scores reproduce bit
for bit), and it brings old rows up to date when a metric is added or fixed (``write=True``
rewrites the results file atomically with the recomputed scores).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from mbbench import catalog
from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.evaluation.evaluate import apply_scores, validate_labels
from mbbench.evaluation.labels import LabelStore
from mbbench.evaluation.results import ResultStore, latest_rows
from mbbench.evaluation.rows import ResultRow

SCORE_FIELDS = ("ari", "ari_episode", "nmi", "k_estimated", "k_true")


@dataclass
class Rescored:
    """One row's rescore: ``same``, ``differs``, ``no-labels``, ``failed-row``, ``error`` or
    ``superseded`` (a later row of the same measurement replaced it, and its labels)."""

    file: str
    row: ResultRow
    outcome: str
    detail: str = ""
    rescored: ResultRow | None = None


def rescore_file(path: str | Path) -> list[Rescored]:
    """Rescore every row of one results file (datasets are loaded once each)."""
    store, labels = ResultStore(path), LabelStore(path)
    datasets: dict[str, Trajectories] = {}
    out = []
    rows = store.read()
    latest = {id(row) for row in latest_rows(rows)}
    for row in rows:
        if id(row) not in latest:  # a rerun's labels overwrote this row's sidecar
            out.append(Rescored(str(path), row, "superseded"))
            continue
        if row.kind != "clustering":  # downstream rows score policies, not labels
            out.append(Rescored(str(path), row, "downstream"))
            continue
        if not row.ok:
            out.append(Rescored(str(path), row, "failed-row"))
            continue
        if not labels.has(row):
            out.append(Rescored(str(path), row, "no-labels", "row predates stored labels"
                                if row.labels_sha256 is None else "labels file missing"))
            continue
        try:
            data = datasets.get(row.dataset)
            if data is None:
                data = datasets[row.dataset] = catalog.load_dataset(row.dataset)
            if data.sha256() != row.dataset_sha256:
                raise MbbenchError(f"local {row.dataset} has sha256 {data.sha256()[:12]}, the "
                                   f"row was measured on {str(row.dataset_sha256)[:12]}")
            predicted = validate_labels(labels.load(row), data)
        except Exception as exc:  # one unreadable row must not stop the others
            out.append(Rescored(str(path), row, "error", str(exc)))
            continue
        fresh = copy.deepcopy(row)
        apply_scores(fresh, data, predicted)
        diffs = {f: (getattr(row, f), getattr(fresh, f)) for f in SCORE_FIELDS
                 if getattr(row, f) != getattr(fresh, f)}
        detail = ", ".join(f"{f} {a!r} -> {b!r}" for f, (a, b) in diffs.items())
        out.append(Rescored(str(path), row, "differs" if diffs else "same", detail, fresh))
    return out


def rescore(paths: Sequence[str | Path], write: bool = False) -> list[Rescored]:
    """Rescore every file; with ``write`` replace each differing row's scores in place."""
    results = []
    for path in paths:
        if not Path(path).exists():
            raise MbbenchError(f"{path}: no such results file")
        found = rescore_file(path)
        if write and any(r.outcome == "differs" for r in found):
            ResultStore(path).rewrite(r.rescored if r.outcome == "differs" else r.row
                                      for r in found)
        results.extend(found)
    return results


def format_rescore(results: Sequence[Rescored]) -> str:
    """Counts per file and outcome, then one line per row that differs or errs."""
    lines = []
    for file in dict.fromkeys(r.file for r in results):
        mine = [r for r in results if r.file == file]
        counts = {o: sum(r.outcome == o for r in mine)
                  for o in ("same", "differs", "no-labels", "failed-row", "error",
                            "downstream", "superseded")}
        lines.append(f"{file}: " + ", ".join(f"{n} {o}" for o, n in counts.items() if n))
        for r in mine:
            if r.outcome in ("differs", "error"):
                lines.append(f"  {r.outcome}: {r.row.method} {r.row.dataset} seed "
                             f"{r.row.seed}: {r.detail}")
    return "\n".join(lines)

