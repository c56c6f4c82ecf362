"""A campaign (`mbbench run`): evaluate methods x datasets x seeds, keep every row and its
labels, skip the measurements already stored."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mbbench import catalog, storage
from mbbench.errors import MbbenchError
from mbbench.evaluation.evaluate import Job, Outcome, run_job
from mbbench.evaluation.extractions import ExtractionIndex
from mbbench.evaluation.labels import LabelStore
from mbbench.evaluation.results import ResultStore
from mbbench.evaluation.rows import ResultRow, planned_row
from mbbench.methods.base import ClusteringMethod, coerce_params
from mbbench.methods.registry import get_method
from mbbench.parallel import Crashed, memory_stop_limit, run_parallel
from mbbench.provenance import row_provenance

DEFAULT_RESULTS = Path("runs/results.jsonl")


def dataset_sha256(dataset_id: str) -> str:
    """The stored hash of a local dataset, or the hash of a built-in one (cheap to rebuild)."""
    if storage.exists(dataset_id):
        return storage.read_summary(dataset_id)["sha256"]
    return catalog.load_dataset(dataset_id).sha256()


def split_params(
    classes: Sequence[type[ClusteringMethod]], raw: dict[str, str]
) -> dict[str, dict[str, Any]]:
    """Assign ``key=value`` (every method that has ``key``) and ``method:key=value`` params."""
    per_method: dict[str, dict[str, str]] = {cls.name: {} for cls in classes}
    for key, value in raw.items():
        scope, sep, name = key.rpartition(":")
        if sep:
            if scope not in per_method:
                raise MbbenchError(f"--param {key}: method {scope!r} is not being run")
            per_method[scope][name] = value
            continue
        owners = [cls.name for cls in classes if name in cls.param_defaults()]
        if not owners:
            raise MbbenchError(f"--param {key}: no method being run has a hyperparameter {key!r}")
        for owner in owners:
            per_method[owner][name] = value
    return {cls.name: coerce_params(cls, per_method[cls.name]) for cls in classes}


def run_clustering(
    methods: Sequence[str | type[ClusteringMethod]],
    datasets: Sequence[str],
    seeds: Sequence[int] = (0,),
    params: dict[str, dict[str, Any]] | None = None,
    results: str | Path | None = DEFAULT_RESULTS,
    workers: int = 1,
    backend: str = "loky",
    time_limit: float | None = None,
    force: bool = False,
    progress: bool = True,
    max_memory_gb: float | None = None,
    shas: dict[str, str] | None = None,
    reuse_extractions: bool = False,
) -> list[ResultRow]:
    """Evaluate every (method, dataset, seed); return the rows of this run, cached ones too.
    ``shas``: the datasets' sha256 where the caller knows them (a sweep's derived points),
    so they are not hashed again.

    Rows already in ``results`` with status ok are not recomputed unless ``force`` or an
    older ``revision`` of their method made them (the new row replaces the old), nor are
    rows of jobs the memory watchdog stopped, unless ``max_memory_gb`` is higher than the
    limit they passed (they would pass it again: a resumed sweep does not rerun DBSCAN's 6 GB
    graphs, and without a limit the OS would stop them instead); every new
    row is appended to ``results`` as soon as it arrives, after its labels are written to the
    store's ``.labels`` folder (None: keep rows in memory only). A job whose worker process
    dies (``workers > 1`` or ``max_memory_gb``) becomes a failed row naming why.
    ``reuse_extractions``: a staged method (``extraction_method``) whose first stage the store
    already holds runs only its later stage (:mod:`mbbench.evaluation.extractions`).
    """
    classes = [get_method(m) if isinstance(m, str) else m for m in methods]
    params = params or {}
    ids = [catalog.canonical_id(d) for d in datasets]
    shas = {d: (shas or {}).get(d) or dataset_sha256(d) for d in ids}
    store = ResultStore(results) if results is not None else None
    label_store = LabelStore(results) if results is not None else None
    stored = [] if store is None else store.read()
    done = {} if force else {r.identity(): r for r in stored
                             if r.ok or _stopped_again(r, max_memory_gb)}
    extractions = ExtractionIndex(stored if reuse_extractions else [], label_store)
    jobs, rows, planned_rows = [], [], {}
    for cls in classes:
        method_params = params.get(cls.name, {})
        instance = cls(**method_params)
        for dataset in ids:
            for seed in seeds:
                planned = planned_row(instance, dataset, shas[dataset], seed)
                cached = done.get(planned.identity())
                if cached is not None and cached.method_revision >= cls.revision:
                    cached.cached = True
                    rows.append(cached)
                    continue
                # The class itself travels to the worker, so methods registered at run time (in
                # a script or a test) work there too; joblib pickles importable ones by name.
                jobs.append(Job(cls, dataset, seed, method_params, time_limit,
                                extractions.find(instance, dataset, shas[dataset], seed)))
                planned_rows[cls.name, dataset, seed] = planned
    for outcome in run_parallel(run_job, jobs, workers=workers, backend=backend,
                                progress=progress, desc="evaluating",
                                max_memory_gb=max_memory_gb):
        if isinstance(outcome, Crashed):  # the worker died: a failed row, the run goes on
            # the planned row, identity and all, so that a rerun finds it (the worker died
            # before it could hash the data)
            job = outcome.job
            planned = planned_rows[job.method.name, job.dataset, job.seed]
            outcome = Outcome(dataclasses.replace(planned, error=outcome.reason,
                                                  **row_provenance()), None)
        row, labels = outcome
        if store is not None:
            if labels is not None:
                label_store.save(row, labels)
            store.append(row)
        rows.append(row)
    return rows


def _stopped_again(row: ResultRow, max_memory_gb: float | None) -> bool:
    """Would this failed row's job pass the memory limit again? Memory use is a property of
    the method and the data, so a job stopped at a limit at least this high would be too, and
    one run with no limit at all would be stopped by the OS: only a higher limit retries it
    (or ``force``)."""
    limit = memory_stop_limit(row.error)
    return limit is not None and (max_memory_gb is None or max_memory_gb <= limit)


def format_rows(rows: Sequence[ResultRow]) -> str:
    """A plain-text table of result rows for the terminal."""
    header = (f"{'method':<20} {'dataset':<34} {'seed':>4} {'status':<7} {'ARI':>6} "
              f"{'ARI-ep':>6} {'NMI':>6} {'K':>7} {'time s':>7}")
    lines = [header, "-" * len(header)]
    for r in sorted(rows, key=lambda r: (r.dataset, r.method, r.seed)):
        if r.ok:
            k = f"{r.k_estimated}/{r.k_true}"
            cells = f"{r.ari:6.3f} {r.ari_episode:6.3f} {r.nmi:6.3f} {k:>7} {r.time_s:7.2f}"
        else:
            cells = f"failed: {r.error}"
        status = "cached" if r.cached else r.status
        lines.append(f"{r.method:<20} {r.dataset:<34} {r.seed:>4} {status:<7} {cells}")
    return "\n".join(lines)
