"""``datasets.json``: the sha256 of every generated dataset, its version history, and checking
local copies against it.

The manifest sits under the datasets root (``$MINARI_DATASETS_PATH/datasets.json``); the
repository commits a copy for the standard preset (``zoo/datasets.json``) so that anyone who
regenerates the datasets can check they got the same bytes (``mbbench verify``).

Versions. A dataset id ends in ``-vN``, and N goes up whenever the bytes change: the mix stage
asks :func:`version_for` which N a freshly built dataset gets (the N already recorded for the
same sha256, else one past the highest recorded for that name), and :func:`update_manifest`
marks every older version of a name ``superseded_by`` the newest one. Superseded entries stay
in the manifest, so the leaderboard can tell rows measured on an old version (stale) from
current ones.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from mbbench import storage
from mbbench.atomic import read_json, write_json_atomic
from mbbench.errors import MbbenchError

FORMAT = "mbbench-datasets-v1"
FILENAME = "datasets.json"


def default_path() -> Path:
    return storage.datasets_root() / FILENAME


def read_manifest(path: str | Path | None = None) -> dict[str, Any]:
    """The manifest's entries by dataset id (empty when the file does not exist yet)."""
    path = Path(path) if path is not None else default_path()
    if not path.is_file():
        return {}
    return dict(read_json(path, expect_format=FORMAT, kind="datasets manifest")["datasets"])


def split_version(dataset_id: str) -> tuple[str, int]:
    """``mbbench/hopper/standard-mixed-v2`` -> (``mbbench/hopper/standard-mixed``, 2)."""
    match = re.fullmatch(r"(.+)-v(\d+)", dataset_id)
    if match is None:
        raise MbbenchError(f"dataset id {dataset_id!r} has no -vN version suffix")
    return match.group(1), int(match.group(2))


def version_for(name: str, sha256: str, manifests: Iterable[dict[str, Any]]) -> int:
    """The version of dataset ``name`` (an id without ``-vN``) whose bytes hash to ``sha256``:
    the one already recorded with that hash, else one past the highest recorded (0 if none)."""
    highest = -1
    for entries in manifests:
        for dataset_id, entry in entries.items():
            base, version = split_version(dataset_id)
            if base != name:
                continue
            if entry["sha256"] == sha256:
                return version
            highest = max(highest, version)
    return highest + 1


def update_manifest(entries: dict[str, dict[str, Any]], path: str | Path | None = None) -> Path:
    """Add or replace entries, keeping the others, and mark each name's older versions as
    superseded by its newest; the file is rewritten atomically."""
    path = Path(path) if path is not None else default_path()
    merged = {**read_manifest(path), **entries}
    newest: dict[str, tuple[int, str]] = {}
    for dataset_id in merged:
        base, version = split_version(dataset_id)
        newest[base] = max(newest.get(base, (-1, "")), (version, dataset_id))
    for dataset_id, entry in merged.items():
        latest = newest[split_version(dataset_id)[0]][1]
        merged[dataset_id] = {k: v for k, v in entry.items() if k != "superseded_by"}
        if latest != dataset_id:
            merged[dataset_id]["superseded_by"] = latest
    write_json_atomic(path, {"format": FORMAT, "datasets": dict(sorted(merged.items()))})
    return path


def current_entries(entries: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The entries that no newer version supersedes."""
    return {i: e for i, e in entries.items() if "superseded_by" not in e}


def manifest_entry(dataset_id: str, summary: dict[str, Any], extra: dict[str, Any]) -> dict:
    return {"sha256": summary["sha256"], "episodes": summary["episodes"],
            "transitions": summary["steps"], **extra}


def verify(path: str | Path | None = None, ids: list[str] | None = None) -> list[dict[str, str]]:
    """Recompute each listed local dataset's sha256 and compare it with the manifest.

    Returns one row per dataset with ``status`` ``ok``, ``missing`` (not generated here),
    ``mismatch`` (generated, different bytes), ``unreadable`` or ``superseded`` (an old version,
    not checked unless named), plus the two hashes.
    """
    entries = read_manifest(path)
    if not entries:
        raise MbbenchError(f"{path or default_path()}: no manifest or no datasets in it; run "
                           "`mbbench generate` first or pass --manifest")
    unknown = sorted(set(ids or []) - set(entries))
    if unknown:
        raise MbbenchError(f"not in the manifest: {', '.join(unknown)}")
    rows = []
    for dataset_id in ids or sorted(entries):
        expected = entries[dataset_id]["sha256"]
        if "superseded_by" in entries[dataset_id] and not ids:
            rows.append({"id": dataset_id, "status": "superseded", "expected": expected,
                         "actual": entries[dataset_id]["superseded_by"]})
            continue
        if not storage.exists(dataset_id):
            rows.append({"id": dataset_id, "status": "missing", "expected": expected,
                         "actual": ""})
            continue
        try:
            actual = storage.load_dataset(dataset_id).sha256()
        except MbbenchError as exc:  # a corrupt file is a finding, not a crash
            rows.append({"id": dataset_id, "status": "unreadable", "expected": expected,
                         "actual": str(exc)})
            continue
        rows.append({"id": dataset_id, "status": "ok" if actual == expected else "mismatch",
                     "expected": expected, "actual": actual})
    return rows
