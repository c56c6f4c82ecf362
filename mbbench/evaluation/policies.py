"""Trained-policy results kept beside the results store, so no policy is trained twice.

A downstream row needs many policies (Multi, one per cluster, one per true behaviour), and
many rows share them: Multi and the oracle's policies are the same for every method, and a
method that recovers a behaviour exactly trains on the very rows the oracle does. A policy is
therefore identified by what decides it (the dataset's sha256, the sha256 of its training
rows, the training spec and the seed), and its learning curve is written to
``<results>.policies/<key>.json`` atomically as soon as it is trained. An interrupted campaign
resumes with the policies that are missing, each from its last checkpoint (``<key>.partial.pt``,
the torch backend's trainer state); failures are not kept, so a rerun retries them. A store can
take a policy another store already trained under the same key (:meth:`PolicyStore.adopt`):
the budget ladder's Multi and true-behaviour policies are those of the long downstream budget.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mbbench.atomic import read_json, write_json_atomic
from mbbench.evaluation.rows import canonical_json


def rows_sha256(rows: np.ndarray) -> str:
    """Hash of a training set's transition indices (as little-endian int64)."""
    return hashlib.sha256(np.ascontiguousarray(rows, dtype="<i8").tobytes()).hexdigest()


def policy_key(dataset_sha256: str, rows_sha: str, training: dict[str, Any], seed: int) -> str:
    """A short, filename-safe digest of everything that decides a trained policy."""
    identity = canonical_json([dataset_sha256, rows_sha, training, int(seed)])
    return hashlib.sha256(identity.encode()).hexdigest()[:24]


class PolicyStore:
    """The ``<results>.policies/`` folder of one results file."""

    def __init__(self, results_path: str | os.PathLike):
        results_path = Path(results_path)
        self.root = results_path.with_name(results_path.name + ".policies")

    def path(self, key: str) -> Path:
        return self.root / f"{key}.json"

    def get(self, key: str) -> dict[str, Any] | None:
        path = self.path(key)
        if not path.is_file():
            return None
        return read_json(path, "; delete it to retrain the policy")

    def put(self, key: str, result: dict[str, Any]) -> None:
        write_json_atomic(self.path(key), result)

    def adopt(self, key: str, others: Sequence[PolicyStore]) -> dict[str, Any] | None:
        """The policy ``key`` from the first of ``others`` that has it, copied into this
        store (so the store stays complete without them), or None."""
        for other in others:
            result = other.get(key)
            if result is not None:
                self.put(key, result)
                return result
        return None

    def partial(self, key: str) -> Path:
        """Where an unfinished policy's trainer state waits for the next run."""
        return self.root / f"{key}.partial.pt"

    def resumable(self, job: Any) -> Any:
        """``job`` (a ``PolicyJob``) with its trainer state kept here between runs."""
        return dataclasses.replace(job, resume_path=str(self.partial(job.key)))
