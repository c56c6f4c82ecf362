"""``datasets.json``: the sha256 of every generated dataset, and checking local copies against it.

The manifest sits under the datasets root (``$MINARI_DATASETS_PATH/datasets.json``); the
repository commits a copy for the standard preset (``zoo/datasets.json``) so that anyone who
regenerates the datasets can check they got the same bytes (``mbbench verify``).
"""

from __future__ import annotations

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


def update_manifest(entries: dict[str, dict[str, Any]], path: str | Path | None = None) -> Path:
    """Add or replace entries, keeping the others; the file is rewritten atomically."""
    path = Path(path) if path is not None else default_path()
    merged = {**read_manifest(path), **entries}
    write_json_atomic(path, {"format": FORMAT, "datasets": dict(sorted(merged.items()))})
    return path


def manifest_entry(dataset_id: str, summary: dict[str, Any], extra: dict[str, Any]) -> dict:
    return {"sha256": summary["sha256"], "episodes": summary["episodes"],
            "transitions": summary["steps"], **extra}


def verify(path: str | Path | None = None, ids: list[str] | None = None) -> list[dict[str, str]]:
    """Recompute each listed local dataset's sha256 and compare it with the manifest.

    Returns one row per dataset with ``status`` ``ok``, ``missing`` (not generated here) or
    ``mismatch`` (generated, different bytes) or ``unreadable``, plus the two hashes.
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
