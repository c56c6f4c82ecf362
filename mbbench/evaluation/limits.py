"""Time limits and peak-memory measurement for one method run.

The time limit is a SIGALRM timer: it interrupts Python code (and sleeps) as soon as it fires,
and a method stuck inside one long C call when that call returns. It works in the main thread
of a process, which is where both the in-process evaluator and joblib's loky workers run jobs;
elsewhere the limit is checked after the run. Peak memory is the process's peak resident set
size (VmHWM), reset before the run via /proc/self/clear_refs, minus the resident size before.
Before the baseline, glibc returns freed heap pages to the OS
(``malloc_trim``): in a long-lived worker the next run otherwise reuses memory an earlier run
freed, its resident size never rises, and it reads as using nothing (kmeans-actions on Hopper:
3.7 MiB in a fresh process, 0.0 on its second run).
A method runs on one thread (:func:`one_thread`), so that its time measures the method and not
how many cores the machine had free.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import functools
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

from threadpoolctl import threadpool_limits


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


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """Run the block with one thread in every thread pool: BLAS and OpenMP (threadpoolctl)
    and torch's, where the method loaded torch. A lone worker otherwise gets a thread per core
    (joblib's default), and on a machine busy with other jobs its threads wait for each other:
    pg-kmeans on 10k Hopper transitions took 37 s of CPU time so, against 0.9 s on one thread."""
    torch = sys.modules.get("torch")
    threads = torch.get_num_threads() if torch is not None else None
    with threadpool_limits(limits=1):
        if torch is not None:
            torch.set_num_threads(1)
        try:
            yield
        finally:
            if torch is not None:
                torch.set_num_threads(threads)


def _status_kb(field: str) -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


@functools.cache
def _malloc_trim() -> Callable[[int], int] | None:
    """glibc's ``malloc_trim``, looked up once (``find_library`` runs ldconfig), or None."""
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name).malloc_trim if name else None
    except (OSError, AttributeError):  # not glibc: no malloc_trim
        return None


def _release_free_heap() -> None:
    """Hand glibc's free heap back to the OS (a no-op off glibc). Without ``gc.collect()``,
    which took 0.4 s in a worker holding a loaded dataset: arrays are freed by refcount."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


class PeakMemory:
    """Context manager: ``.mb`` is the extra peak resident memory of the block, in MiB."""

    def __init__(self) -> None:
        self.mb: float | None = None

    def __enter__(self) -> PeakMemory:
        _release_free_heap()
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
