"""Predicted labels kept beside the results store, so scores can be recomputed without rerunning.

Following clustbench, a run keeps what the method returned and scores it afterwards: a new
metric, a downstream run or a rescore reads the labels instead of clustering again (about an
hour for the standard Humanoid row). Each row's labels are one compressed ``.npz`` in the folder
``<results>.labels/``, named by the row's identity hash, written atomically before the row is
appended; the row records their sha256, which :meth:`LabelStore.load` checks.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
from pathlib import Path

import numpy as np

from mbbench.atomic import atomic_path
from mbbench.errors import MbbenchError
from mbbench.evaluation.rows import ResultRow


def labels_sha256(labels: np.ndarray) -> str:
    """Hash of the label values (as little-endian int64), independent of the stored dtype."""
    return hashlib.sha256(np.ascontiguousarray(labels, dtype="<i8").tobytes()).hexdigest()


def compact(labels: np.ndarray) -> np.ndarray:
    """The smallest signed integer dtype that holds ``labels`` (cluster ids are small)."""
    if labels.size == 0:
        return labels.astype(np.int8)
    for dtype in (np.int8, np.int16, np.int32):
        info = np.iinfo(dtype)
        if info.min <= labels.min() and labels.max() <= info.max:
            return labels.astype(dtype)
    return labels.astype(np.int64)


class LabelStore:
    """The ``<results>.labels/`` folder of one results file."""

    def __init__(self, results_path: str | os.PathLike):
        results_path = Path(results_path)
        self.root = results_path.with_name(results_path.name + ".labels")

    def path(self, row: ResultRow) -> Path:
        return self.root / f"{row.identity_hash()}.npz"

    def save(self, row: ResultRow, labels: np.ndarray) -> Path:
        """Write ``labels`` for ``row`` (whose ``labels_sha256`` must already be set)."""
        if row.labels_sha256 != labels_sha256(labels):
            raise MbbenchError(f"{row.method} seed {row.seed}: labels do not match the row's "
                               "labels_sha256")
        target = self.path(row)
        with atomic_path(target, suffix=".npz") as tmp, open(tmp, "wb") as handle:
            np.savez_compressed(handle, labels=compact(labels))
        return target

    def has(self, row: ResultRow) -> bool:
        return row.labels_sha256 is not None and self.path(row).exists()

    def load(self, row: ResultRow) -> np.ndarray:
        """The row's labels as int64, or a clear error (missing, corrupt, or not the row's)."""
        path = self.path(row)
        if row.labels_sha256 is None:
            raise MbbenchError(f"{row.method} seed {row.seed} on {row.dataset}: the row "
                               "records no labels")
        if not path.exists():
            raise MbbenchError(f"{path}: labels of {row.method} seed {row.seed} on "
                               f"{row.dataset} are missing")
        try:
            with np.load(path, allow_pickle=False) as archive:
                labels = archive["labels"].astype(np.int64)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
            raise MbbenchError(f"{path}: unreadable labels file ({exc})") from exc
        if labels_sha256(labels) != row.labels_sha256:
            raise MbbenchError(f"{path}: labels differ from the row's labels_sha256 "
                               "(file replaced or corrupt)")
        return labels
