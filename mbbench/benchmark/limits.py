"""Time limits and peak-memory measurement for one method run.

The time limit is a SIGALRM timer: it interrupts Python code (and sleeps) as soon as it fires,
and a method stuck inside one long C call when that call returns. It works in the main thread
of a process, which is where both the in-process evaluator and joblib's loky workers run jobs;
elsewhere the limit is checked after the run. Peak memory is the process's peak resident set
size (VmHWM), reset before the run via /proc/self/clear_refs, minus the resident size before.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from pathlib import Path


class TimeLimitExceeded(Exception):
    """Raised inside the method when its time limit fires."""


@contextlib.contextmanager
def time_limit(seconds: float | None) -> Iterator[None]:
    """Raise :class:`TimeLimitExceeded` in the block after ``seconds`` (None: no limit)."""
    usable = (
        seconds is not None
        and seconds > 0
        and hasattr(signal, "setitimer")
        and threading.current_thread() is threading.main_thread()
    )
    if not usable:
        yield
        return

    def _fire(signum, frame):
        raise TimeLimitExceeded(f"exceeded the time limit of {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, _fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _status_kb(field: str) -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


class PeakMemory:
    """Context manager: ``.mb`` is the extra peak resident memory of the block, in MiB."""

    def __init__(self) -> None:
        self.mb: float | None = None

    def __enter__(self) -> PeakMemory:
        try:
            Path("/proc/self/clear_refs").write_text("5")  # reset VmHWM to the current RSS
            self._reset = True
        except OSError:
            self._reset = False
        self._start = _status_kb("VmRSS")
        return self

    def __exit__(self, *exc) -> None:
        peak = _status_kb("VmHWM")
        if self._reset and peak is not None and self._start is not None:
            self.mb = max(peak - self._start, 0) / 1024.0
