"""A staged method's first stage, taken from a row the store already holds.

``behaviour-aware-refined`` begins with exactly ``behaviour-aware``'s labels for the same seed
(:attr:`~mbbench.methods.base.ClusteringMethod.extraction_method`). When the refinement changes,
``mbbench run --reuse-extractions`` runs only the refinement on the stored extraction instead of
the whole method again: the labels are the same as a whole run's (tests/test_extractions.py,
tests/test_refined.py); the row's times add the extraction row's to the continuation's, and its
``runtime`` names the row it continued (``extraction_from``), out of its identity. Only rows
stored before the run are used.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from mbbench.errors import MbbenchError
from mbbench.evaluation.labels import LabelStore
from mbbench.evaluation.rows import ResultRow, planned_row
from mbbench.methods.base import ClusteringMethod
from mbbench.methods.registry import get_method


@dataclass(frozen=True)
class StoredExtraction:
    """The labels of an extraction method's ok row, and what they cost to compute."""

    labels: np.ndarray
    time_s: float
    cpu_s: float | None
    peak_memory_mb: float | None
    row_hash: str  # the identity hash of the row they come from

    @classmethod
    def of(cls, row: ResultRow, labels: np.ndarray) -> StoredExtraction:
        return cls(labels, row.time_s or 0.0, row.cpu_s, row.peak_memory_mb, row.identity_hash())


class ExtractionIndex:
    """The store's ok rows of extraction methods, found by the row a staged method's first
    stage would write."""

    def __init__(self, rows: Iterable[ResultRow], label_store: LabelStore):
        self._rows = {row.identity(): row for row in rows if row.ok}
        self._labels = label_store

    def find(self, method: ClusteringMethod, dataset: str, sha256: str, seed: int
             ) -> StoredExtraction | None:
        """``method``'s first stage on (dataset, seed), or None: the method has no first stage,
        no current row of it is stored, or its labels will not load (then the whole method
        runs, with a warning naming why)."""
        if method.extraction_method is None or not self._rows:
            return None
        extractor = get_method(method.extraction_method)(**method.extraction_params())
        row = self._rows.get(planned_row(extractor, dataset, sha256, seed).identity())
        if row is None or row.method_revision < extractor.revision:
            return None
        try:
            return StoredExtraction.of(row, self._labels.load(row))
        except MbbenchError as exc:
            warnings.warn(f"{method.name} seed {seed} on {dataset}: the stored extraction is "
                          f"not used, the whole method runs ({exc})", stacklevel=2)
            return None
