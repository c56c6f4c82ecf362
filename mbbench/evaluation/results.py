"""The results store: one JSON object per line, appended as results arrive.

Each row is written with a single ``write`` of a complete line followed by flush and fsync, so
an interrupted run loses at most the row being written. A final line without its newline (the
trace of such an interruption) is ignored with a warning; a malformed line anywhere else is an
error naming the file and line. Rows are :class:`~mbbench.evaluation.rows.ResultRow`; their
labels live beside the file (:mod:`mbbench.evaluation.labels`).
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from mbbench.atomic import write_text_atomic
from mbbench.errors import MbbenchError
from mbbench.evaluation.rows import ResultRow


class ResultStore:
    """Append-only JSON-lines file of result rows."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    def read(self) -> list[ResultRow]:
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
            rows.append(ResultRow.from_dict(row, where=f"{self.path}: line {number}"))
        return rows

    def append(self, row: ResultRow) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        line = json.dumps(row.to_dict(), sort_keys=True, default=_jsonable) + "\n"
        needs_newline = False
        if self.path.exists() and self.path.stat().st_size > 0:
            with open(self.path, "rb") as handle:
                handle.seek(-1, os.SEEK_END)
                needs_newline = handle.read(1) != b"\n"  # after an interrupted write
        with open(self.path, "a") as handle:
            handle.write(("\n" if needs_newline else "") + line)
            handle.flush()
            os.fsync(handle.fileno())

    def rewrite(self, rows: Iterable[ResultRow]) -> None:
        """Replace the whole file with ``rows`` atomically (used by ``mbbench rescore``)."""
        text = "".join(json.dumps(r.to_dict(), sort_keys=True, default=_jsonable) + "\n"
                       for r in rows)
        write_text_atomic(self.path, text)


def latest_rows(rows: Iterable[ResultRow]) -> list[ResultRow]:
    """The last row of every identity, in first-seen order."""
    latest: dict[tuple, ResultRow] = {}
    for row in rows:
        latest[row.identity()] = row
    return list(latest.values())


def _jsonable(value: Any) -> Any:
    if hasattr(value, "item"):
        return value.item()
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)
