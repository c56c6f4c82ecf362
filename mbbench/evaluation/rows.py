"""The one result-row type: what a measurement is (its identity) and what it found.

Every consumer (the run's skip-finished check, the results store, the leaderboard, rescoring)
decides "is this the same measurement?" through :meth:`ResultRow.identity`, so the rule lives in
one place. Settings that cannot change the labels (an output folder, a device) are kept apart in
``runtime`` and are never part of the identity, so a run with diagnostics on is the same
measurement as one without.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

from mbbench.errors import MbbenchError
from mbbench.methods.base import ClusteringMethod

#: Row format written by this version; older files are rewritten once, not read with shims.
SCHEMA = 2
#: "clustering": a method's labels and their ARI; "downstream": policies learned from them.
KINDS = ("clustering", "downstream")


@dataclass
class ResultRow:
    """One (method, hyperparameters, dataset, seed) measurement, successful or failed."""

    method: str
    dataset: str
    seed: int
    params: dict[str, Any] = field(default_factory=dict)  # hyperparameters that shape labels
    runtime: dict[str, Any] = field(default_factory=dict)  # settings that do not (device, ...)
    kind: str = "clustering"
    track: str = "estimates-k"  # "given-k": the method was told the true K
    dataset_sha256: str | None = None
    task: str | None = None
    preset: str | None = None
    variant: str | None = None
    status: str = "failed"
    error: str | None = None
    # scores (status ok)
    ari: float | None = None  # transition-level ARI, the primary score
    ari_episode: float | None = None
    nmi: float | None = None
    k_estimated: int | None = None
    k_true: int | None = None
    label_level: str | None = None  # "episode" or "transition"
    labels_sha256: str | None = None  # of the stored labels (see mbbench.evaluation.labels)
    time_s: float | None = None  # wall time of fit_predict
    cpu_s: float | None = None  # its process CPU time: the same on a busy machine, wall is not
    peak_memory_mb: float | None = None
    # kind "downstream": how the policies were trained (part of the identity) and what they
    # scored (Multi, Uni*, Uni-offline, Oracle Uni*, every cluster's policy and curve)
    training: dict[str, Any] = field(default_factory=dict)
    downstream: dict[str, Any] = field(default_factory=dict)
    # the clustering method's ``revision`` when the row was made (a downstream row: that of
    # the method whose clusters it trained on); rows written before revisions existed read 0
    method_revision: int = 0
    # provenance
    versions: dict[str, str] = field(default_factory=dict)
    git_commit: str | None = None
    timestamp: str | None = None
    schema: int = SCHEMA
    cached: bool = field(default=False, compare=False)  # served from the store, not recomputed

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def identity(self) -> tuple:
        """What makes two rows the same measurement: a rerun replaces, never duplicates. A
        downstream row is also told apart by its training (algorithm, budget, backend)."""
        base = (self.kind, self.method, canonical_json(self.params),
                self.dataset_sha256 or self.dataset, self.seed)
        return base + (canonical_json(self.training),) if self.kind == "downstream" else base

    def identity_hash(self) -> str:
        """A short, filename-safe digest of :meth:`identity` (names the labels sidecar)."""
        return hashlib.sha256(repr(self.identity()).encode()).hexdigest()[:20]

    def column(self) -> tuple[str, str]:
        """The leaderboard column: method and its label-shaping hyperparameters."""
        return self.method, canonical_json(self.params)

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data.pop("cached")
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "row") -> ResultRow:
        """Parse a stored row, with an error naming ``where`` for anything malformed."""
        if data.get("schema") != SCHEMA:
            raise MbbenchError(f"{where}: row schema {data.get('schema')!r}, expected {SCHEMA} "
                               "(rows of older mbbench versions must be rerun)")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise MbbenchError(f"{where}: unknown field(s) {', '.join(unknown)}")
        missing = [n for n in ("method", "dataset", "seed") if n not in data]
        if missing:
            raise MbbenchError(f"{where}: missing field(s) {', '.join(missing)}")
        if data.get("kind", "clustering") not in KINDS:
            raise MbbenchError(f"{where}: unknown kind {data['kind']!r}; known: {KINDS}")
        return cls(**data)


def canonical_json(value: Any) -> str:
    """Key-sorted JSON: equal settings always give equal strings."""
    return json.dumps(value, sort_keys=True, default=str)


def planned_row(method: ClusteringMethod, dataset: str, sha256: str, seed: int) -> ResultRow:
    """The identity-bearing part of the row a job would write (to look it up in the store)."""
    params, _ = method.identity_params()
    return ResultRow(method=method.name, dataset=dataset, seed=seed, params=params,
                     dataset_sha256=sha256, method_revision=method.revision)
