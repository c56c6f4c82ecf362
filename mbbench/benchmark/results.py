"""The results store: one JSON object per line, appended as results arrive.

Each row is written with a single ``write`` of a complete line followed by flush and fsync, so
an interrupted run loses at most the row being written. A final line without its newline (the
trace of such an interruption) is ignored with a warning; a malformed line anywhere else is an
error naming the file and line.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from mbbench.benchmark.evaluate import result_key
from mbbench.errors import MbbenchError


class ResultStore:
    """Append-only JSON-lines file of result rows."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    def read(self) -> list[dict[str, Any]]:
        if not self.path.exists():
            return []
        text = self.path.read_text()
        lines = text.split("\n")
        complete, tail = lines[:-1], lines[-1]
        if tail.strip():
            warnings.warn(f"{self.path}: ignoring an incomplete last line (interrupted write?)",
                          stacklevel=2)
        rows = []
        for number, line in enumerate(complete, start=1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as exc:
                raise MbbenchError(f"{self.path}: line {number} is not valid JSON ({exc})") from exc
            if not isinstance(row, dict):
                raise MbbenchError(f"{self.path}: line {number} is not a JSON object")
            rows.append(row)
        return rows

    def append(self, row: dict[str, Any]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        line = json.dumps(row, sort_keys=True, default=_jsonable) + "\n"
        needs_newline = False
        if self.path.exists() and self.path.stat().st_size > 0:
            with open(self.path, "rb") as handle:
                handle.seek(-1, os.SEEK_END)
                needs_newline = handle.read(1) != b"\n"  # after an interrupted write
        with open(self.path, "a") as handle:
            handle.write(("\n" if needs_newline else "") + line)
            handle.flush()
            os.fsync(handle.fileno())

    def completed_keys(self) -> set[tuple]:
        """Keys of successful rows: a rerun skips these (failed ones are retried)."""
        return {result_key(r) for r in self.read() if r.get("status") == "ok"}


def latest_rows(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The last row of every key, in first-seen order."""
    latest: dict[tuple, dict[str, Any]] = {}
    for row in rows:
        latest[result_key(row)] = row
    return list(latest.values())


def _jsonable(value: Any) -> Any:
    if hasattr(value, "item"):
        return value.item()
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)
