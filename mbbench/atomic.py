"""Atomic file and directory writes: write beside the target, then rename.

A reader never sees a half-written file: until the final ``os.replace`` the target either does
not exist or holds its previous complete content.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path next to ``target``; on success rename it onto ``target``.

    The temporary path sits in the same directory, so the rename stays on one filesystem and is
    atomic. On an exception the temporary file is removed and ``target`` is untouched.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix + ".tmp", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual file mode
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def write_text_atomic(target: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``target`` atomically."""
    with atomic_path(target) as tmp:
        tmp.write_text(text)


def write_json_atomic(target: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented JSON to ``target`` atomically."""
    write_text_atomic(target, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def read_json(path: str | os.PathLike, hint: str = "", expect_format: str | None = None,
              kind: str = "") -> Any:
    """Parse a JSON file we wrote, turning a corrupt one into a clear :class:`MbbenchError`.

    With ``expect_format`` the file must be an object whose ``format`` field has that value
    (``kind`` names the file in the error).
    """
    from mbbench.errors import MbbenchError

    try:
        doc = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise MbbenchError(f"{path}: not valid JSON ({exc}){hint}") from None
    if expect_format is not None and (not isinstance(doc, dict)
                                      or doc.get("format") != expect_format):
        raise MbbenchError(f"{path}: not an mbbench {kind} (format {expect_format})")
    return doc


def replace_directory(staged: Path, target: Path) -> None:
    """Move a fully written directory ``staged`` onto ``target``.

    If ``target`` exists it is first renamed aside and removed only after the new one is in
    place, so at every moment ``target`` is either the old complete tree or the new one.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    aside = None
    if target.exists():
        aside = target.with_name(f".{target.name}.old-{os.getpid()}")
        os.replace(target, aside)
    os.replace(staged, target)
    if aside is not None:
        shutil.rmtree(aside, ignore_errors=True)
