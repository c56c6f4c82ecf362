"""The evaluator: run one method on one dataset with one seed and score it.

Whatever the method does (raise, return labels of the wrong length or dtype, NaN, overrun its
time limit) the evaluator returns a :class:`ResultRow`; a failed row has ``status = "failed"``
and the reason in ``error``, so one bad method never stops a run. :func:`measure` also returns
the validated labels, which the campaign keeps beside the results store.
"""

from __future__ import annotations

import contextlib
import functools
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from mbbench import catalog
from mbbench.data import CANONICAL_ORDER, Trajectories
from mbbench.errors import MbbenchError
from mbbench.evaluation.extractions import StoredExtraction
from mbbench.evaluation.labels import labels_sha256
from mbbench.evaluation.limits import PeakMemory, TimeLimitExceeded, one_thread, time_limit
from mbbench.evaluation.rows import ResultRow
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.registry import current_revision, get_method
from mbbench.metrics import score_labels
from mbbench.provenance import row_provenance

MethodSpec = str | type[ClusteringMethod] | ClusteringMethod


class Outcome(NamedTuple):
    """A result row and the labels it scored (None for a failed row)."""

    row: ResultRow
    labels: np.ndarray | None


class InvalidLabels(Exception):
    """A method's output is not a valid labelling of the dataset."""


@dataclass(frozen=True)
class Job:
    """One (method, params, dataset, seed) evaluation; cheap to send to a worker process."""

    method: str | type[ClusteringMethod]
    dataset: str
    seed: int = 0
    params: dict[str, Any] = field(default_factory=dict)
    time_limit: float | None = None
    extraction: StoredExtraction | None = None  # the method's first stage, already stored


def validate_labels(labels: Any, data: Trajectories) -> np.ndarray:
    """Check a method's output and return it as int64, or raise :class:`InvalidLabels`."""
    if labels is None:
        raise InvalidLabels("returned None instead of labels")
    try:
        array = np.asarray(labels)
    except Exception as exc:
        raise InvalidLabels(f"returned something that is not an array ({exc})") from exc
    if array.ndim != 1:
        raise InvalidLabels(f"labels must be 1-d, got shape {array.shape}")
    if array.shape[0] not in (data.n_episodes, data.n_transitions):
        raise InvalidLabels(
            f"returned {array.shape[0]} labels; expected {data.n_episodes} (one per episode) "
            f"or {data.n_transitions} (one per transition)"
        )
    if array.dtype.kind == "f":
        if np.isnan(array).any():
            raise InvalidLabels(f"labels contain NaN ({int(np.isnan(array).sum())} of them)")
        if not np.all(np.isfinite(array)) or not np.all(array == np.round(array)):
            raise InvalidLabels("labels must be integers, got non-integral floats")
    elif array.dtype.kind not in "biu":
        raise InvalidLabels(f"labels must be integers, got dtype {array.dtype}")
    return array.astype(np.int64)


def evaluate(
    method: MethodSpec,
    data: Trajectories | str,
    seed: int = 0,
    params: dict[str, Any] | None = None,
    time_limit_s: float | None = None,
) -> ResultRow:
    """Run ``method`` on ``data`` with ``seed`` and return its result row.

    ``method`` is a registered name, a :class:`ClusteringMethod` subclass (instantiated with
    ``params``) or an instance. ``data`` is a :class:`Trajectories` or a dataset name.
    """
    return measure(method, data, seed, params, time_limit_s).row


def measure(
    method: MethodSpec,
    data: Trajectories | str,
    seed: int = 0,
    params: dict[str, Any] | None = None,
    time_limit_s: float | None = None,
    extraction: StoredExtraction | None = None,
) -> Outcome:
    """:func:`evaluate`, also returning the labels the row was scored from. With
    ``extraction`` (:mod:`mbbench.evaluation.extractions`) only the method's later stage runs;
    the row's times include the extraction's."""
    if isinstance(data, str):
        data = load_cached(catalog.canonical_id(data))
    instance = _instantiate(method, params)
    row = _base_row(instance, data, seed)
    if not data.has_labels:
        return _failed(row, "dataset has no ground-truth labels on every episode")
    try:
        instance.validate_params()
    except MbbenchError as exc:
        return _failed(row, f"bad hyperparameters: {exc}")
    n_clusters = data.n_behaviours if instance.needs_k else None
    truth = {"ground_truth": data.labels} if instance.uses_ground_truth else {}
    memory = PeakMemory()
    start = time.perf_counter()
    try:
        with memory, one_thread(), time_limit(time_limit_s), _read_only(data) as frozen:
            start = time.perf_counter()  # again: the memory baseline is not the method's time
            cpu_start = time.process_time()
            if extraction is None:
                raw = instance.fit_predict(frozen, n_clusters=n_clusters, seed=seed, **truth)
            else:
                raw = instance.continue_from_extraction(frozen, extraction.labels, seed)
        elapsed = time.perf_counter() - start
        cpu = time.process_time() - cpu_start
        if extraction is not None:
            elapsed, cpu = elapsed + extraction.time_s, cpu + (extraction.cpu_s or 0.0)
            row.runtime = {**row.runtime, "extraction_from": extraction.row_hash}
        labels = validate_labels(raw, data)
    except TimeLimitExceeded as exc:
        return _failed(row, str(exc), time.perf_counter() - start)
    except InvalidLabels as exc:
        return _failed(row, f"invalid labels: {exc}", time.perf_counter() - start)
    except Exception as exc:
        return _failed(row, f"raised {_describe(exc)}", time.perf_counter() - start)
    if time_limit_s is not None and elapsed > time_limit_s:
        return _failed(row, f"exceeded the time limit of {time_limit_s:g} s", elapsed)
    apply_scores(row, data, labels)
    row.status = "ok"
    row.time_s = elapsed
    row.cpu_s = cpu
    row.peak_memory_mb = max(memory.mb, (extraction and extraction.peak_memory_mb) or 0.0)
    return Outcome(row, labels)


def apply_scores(row: ResultRow, data: Trajectories, labels: np.ndarray) -> None:
    """Fill ``row``'s scores from ``labels`` (validated) on ``data``: used by runs and rescore."""
    for name, value in score_labels(data, labels).items():
        setattr(row, name, value)
    row.label_level = "episode" if labels.shape[0] == data.n_episodes else "transition"
    row.labels_sha256 = labels_sha256(labels)


def run_job(job: Job) -> Outcome:
    """Evaluate one job (the unit of work the runner fans out)."""
    try:
        data = load_cached(catalog.canonical_id(job.dataset))
    except MbbenchError as exc:
        return failed_job(job, f"dataset: {exc}")
    return measure(job.method, data, job.seed, job.params, job.time_limit, job.extraction)


def failed_job(job: Job, reason: str) -> Outcome:
    """The failed row of a job that produced none itself (its dataset would not load, or its
    worker process died)."""
    name = job.method if isinstance(job.method, str) else job.method.name
    revision = current_revision(name) if isinstance(job.method, str) else job.method.revision
    row = ResultRow(method=name, dataset=job.dataset, seed=job.seed, params=job.params,
                    error=reason, method_revision=revision, **row_provenance())
    return Outcome(row, None)


# ---------------------------------------------------------------------- internals
@functools.lru_cache(maxsize=2)
def load_cached(dataset_id: str) -> Trajectories:
    """A worker evaluates many jobs on the same dataset; load it once (the downstream campaign
    shares this cache)."""
    return catalog.load_dataset(dataset_id)


def _instantiate(method: MethodSpec, params: dict[str, Any] | None) -> ClusteringMethod:
    if isinstance(method, ClusteringMethod):
        if params:
            raise MbbenchError("pass params to the class, not to an already built method")
        return method
    cls = get_method(method) if isinstance(method, str) else method
    try:
        return cls(**(params or {}))
    except TypeError as exc:
        raise MbbenchError(f"method {cls.name!r}: bad hyperparameters ({exc})") from exc


@contextlib.contextmanager
def _read_only(data: Trajectories) -> Iterator[Trajectories]:
    """Make the dataset's arrays read-only for the block, so a method cannot modify them."""
    arrays = [getattr(data, name) for name in CANONICAL_ORDER]
    previous = [a.flags.writeable for a in arrays]
    for a in arrays:
        a.flags.writeable = False
    try:
        yield data
    finally:
        for a, writeable in zip(arrays, previous, strict=True):
            if writeable:
                a.flags.writeable = True


def _base_row(method: ClusteringMethod, data: Trajectories, seed: int) -> ResultRow:
    meta = data.metadata
    params, runtime = method.identity_params()
    return ResultRow(
        method=method.name, params=params, runtime=runtime, track=method.track,
        dataset=meta.get("id", "in-memory"), dataset_sha256=data.sha256(),
        task=meta.get("task"), preset=meta.get("preset"), variant=meta.get("variant"),
        seed=int(seed), method_revision=method.revision, **row_provenance(),
    )


def _failed(row: ResultRow, reason: str, elapsed: float | None = None) -> Outcome:
    row.status, row.error, row.time_s = "failed", reason, elapsed
    return Outcome(row, None)


def _describe(exc: BaseException) -> str:
    where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    place = f" at {where.filename.rsplit('/', 1)[-1]}:{where.lineno}" if where else ""
    return f"{type(exc).__name__}: {exc}{place}"
