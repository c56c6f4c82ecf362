"""One runner for every fan-out in mbbench (methods x datasets x seeds, tasks x seeds, ...).

``workers=1`` runs the jobs in this process. ``workers=N`` runs them in N loky worker processes
(joblib's process pool), each limited to ``cpu_count // N`` BLAS/OpenMP threads as joblib does,
and ``backend="ray"`` sends them to Ray (a local Ray, or the cluster named by ``RAY_ADDRESS``)
when the ``ray`` extra is installed. Results are yielded as they complete, so callers store them
at once.

A worker that dies (killed by the OS for memory, a segfault, ``kill -9``) does not end the run:
its job is yielded as a :class:`Crashed` result with the reason, the pool is rebuilt and the
other jobs go on. An interrupted run (Ctrl-C, SIGTERM) kills its workers instead of leaving
them to finish their jobs. loky cannot tell which of the jobs in flight killed the worker, so
after a crash every job that was in flight is rerun alone: the one that crashes alone is the
culprit, the others finish normally. ``max_memory_gb`` starts a watchdog in every worker that
stops it (exit code :data:`MEMORY_EXIT_CODE`) as soon as its resident memory passes the limit,
which turns a runaway job into a :class:`Crashed` result before the OS kills anything.
"""

from __future__ import annotations

import os
import re
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass
from typing import Any, TypeVar

from tqdm.auto import tqdm

from mbbench.errors import MbbenchError

T = TypeVar("T")
BACKENDS = ("loky", "ray")
#: Exit code of a worker stopped by the memory watchdog.
MEMORY_EXIT_CODE = 86
#: How often a run waiting on its workers checks that they all live, and how long loky gets to
#: notice a worker's exit itself before the pool is treated as broken (seconds).
_POLL_S = 5.0
_GRACE_S = 10.0
_SIGNAL_NAMES = {9: "SIGKILL", 11: "SIGSEGV", 6: "SIGABRT", 15: "SIGTERM", 7: "SIGBUS"}


@dataclass(frozen=True)
class Crashed:
    """The result of a job whose worker process died before returning."""

    job: Any
    reason: str


def run_parallel(
    func: Callable[[T], Any],
    jobs: Sequence[T],
    workers: int = 1,
    backend: str = "loky",
    progress: bool = True,
    desc: str = "jobs",
    max_memory_gb: float | None = None,
) -> Iterator[Any]:
    """Yield ``func(job)`` for every job (or a :class:`Crashed`), in completion order."""
    if workers < 1:
        raise MbbenchError(f"--workers must be >= 1, got {workers}")
    if backend not in BACKENDS:
        raise MbbenchError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
    if max_memory_gb is not None and max_memory_gb <= 0:
        raise MbbenchError(f"--max-memory must be > 0 GB, got {max_memory_gb}")
    bar = tqdm(total=len(jobs), desc=desc, disable=not progress, leave=False)
    try:
        if backend == "ray":
            results = _run_ray(func, jobs, max_memory_gb)
        elif workers == 1 and max_memory_gb is None:
            results = (func(job) for job in jobs)
        else:
            results = _run_loky(func, jobs, workers, max_memory_gb)
        for result in results:
            yield result
            bar.update()
    finally:
        bar.close()


def completed(results: Iterator[Any], what: str,
              name: Callable[[Any], str] = repr) -> Iterator[Any]:
    """Pass results through; after the last one, raise one :class:`MbbenchError` naming every
    job whose worker died (for stages whose outputs are files: the other jobs' files are
    written, and a rerun of the same command retries only the missing ones)."""
    crashed = []
    for result in results:
        if isinstance(result, Crashed):
            crashed.append(result)
        else:
            yield result
    if crashed:
        raise MbbenchError(f"{what}: " + "; ".join(f"{name(c.job)}: {c.reason}" for c in crashed)
                           + f" ({len(crashed)} job(s); the others finished: rerun the same "
                             "command to retry)")


# ---------------------------------------------------------------------------- loky
def _run_loky(func, jobs, workers, max_memory_gb) -> Iterator[Any]:
    queue = list(jobs)
    while queue:
        crashed, reason = [], ""
        for outcome in _pool_pass(func, queue, workers, max_memory_gb):
            if isinstance(outcome, _Broken):
                crashed.append(outcome.job)
                reason = outcome.reason
            else:
                yield outcome
        if len(crashed) == 1:
            yield Crashed(crashed[0], reason)
            continue
        for job in crashed:  # which one killed the pool? each alone tells
            (outcome,) = _pool_pass(func, [job], 1, max_memory_gb)
            yield Crashed(job, outcome.reason) if isinstance(outcome, _Broken) else outcome


@dataclass(frozen=True)
class _Broken:
    job: Any
    reason: str


def _pool_pass(func, queue: list, workers: int, max_memory_gb: float | None) -> Iterator[Any]:
    """Run jobs from ``queue`` (consumed in place) until it is empty or the pool breaks; the
    jobs in flight when it broke come back as :class:`_Broken`, the rest stay queued."""
    from joblib.externals.loky import get_reusable_executor
    from joblib.externals.loky.process_executor import BrokenProcessPool

    threads = str(max(1, (os.cpu_count() or 1) // workers))
    env = {name: threads for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                      "MKL_NUM_THREADS")}
    executor = get_reusable_executor(max_workers=workers, env=env,
                                     initializer=_start_watchdog, initargs=(max_memory_gb,))
    in_flight: dict[Future, Any] = {}
    broken = False
    try:
        while queue or in_flight:
            while queue and not broken and len(in_flight) < workers:
                job = queue.pop(0)
                in_flight[executor.submit(func, job)] = job
            if not in_flight:
                break
            done, _ = wait(in_flight, timeout=_POLL_S, return_when=FIRST_COMPLETED)
            if not done:
                code = _unnoticed_exit(executor, in_flight)
                if code is not None:  # loky missed a worker's exit: the pool is broken
                    executor.shutdown(wait=False, kill_workers=True)
                    for job in in_flight.values():
                        yield _Broken(job, describe_exit(code, max_memory_gb))
                    return
            for future in done:
                job = in_flight.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool as exc:
                    broken = True
                    result = _Broken(job, describe_crash(exc, max_memory_gb))
                yield result
    except BaseException:  # interrupted (Ctrl-C, SIGTERM, the caller stopped): no orphans
        executor.shutdown(wait=False, kill_workers=True)
        raise


_MEMORY_STOP = "worker stopped: its resident memory passed --max-memory {:g} GB"
_MEMORY_STOP_PATTERN = re.compile(
    re.escape(_MEMORY_STOP).replace(re.escape("{:g}"), r"([0-9.e+-]+)"))


def describe_crash(exc: BaseException, max_memory_gb: float | None = None) -> str:
    """A one-line reason from loky's error (which names the workers' exit codes)."""
    text = str(exc)
    if str(MEMORY_EXIT_CODE) in re.findall(r"EXIT\((\d+)\)", text):
        return describe_exit(MEMORY_EXIT_CODE, max_memory_gb)
    signals = [int(s) for s in re.findall(r"\(-(\d+)\)", text)]
    if signals:
        return describe_exit(-signals[0], max_memory_gb)
    codes = re.findall(r"EXIT\((-?\d+)\)", text)
    if codes:
        return describe_exit(int(codes[0]), max_memory_gb)
    return f"worker process died before returning ({type(exc).__name__})"


def describe_exit(code: int, max_memory_gb: float | None = None) -> str:
    """A one-line reason from a worker's exit code (negative: the signal that killed it)."""
    if code == MEMORY_EXIT_CODE:
        return _MEMORY_STOP.format(max_memory_gb)
    if code < 0:
        number = -code
        name = _SIGNAL_NAMES.get(number, f"signal {number}")
        hint = ", probably out of memory (the OS's OOM killer)" if number == 9 else ""
        return f"worker killed by signal {number} ({name}){hint}; peak RSS unknown"
    return f"worker exited with code {code} before returning"


def _unnoticed_exit(executor, in_flight: dict) -> int | None:
    """The exit code of a worker that has died (a non-zero code: an idle worker's timeout exit
    is 0) while jobs are in flight, and that loky has still not taken out of its pool
    ``_GRACE_S`` later: its manager thread can miss a worker's exit, and the run would then wait
    forever. None while every worker lives or loky may still notice."""
    def dead() -> dict[int, int]:
        processes = dict(getattr(executor, "_processes", {}))
        return {pid: p.exitcode for pid, p in processes.items() if p.exitcode not in (None, 0)}

    if not dead():
        return None
    deadline = time.monotonic() + _GRACE_S
    while time.monotonic() < deadline:
        if any(future.done() for future in in_flight):
            return None
        time.sleep(0.1)
    codes = dead()
    return next(iter(codes.values())) if codes else None


def memory_stop_limit(reason: str | None) -> float | None:
    """The ``--max-memory`` limit in GB that stopped a job, from :func:`describe_crash`'s
    reason (None for any other failure)."""
    match = _MEMORY_STOP_PATTERN.fullmatch(reason or "")
    return float(match.group(1)) if match else None


def _start_watchdog(max_memory_gb: float | None) -> None:
    """In a worker: stop the process once its resident memory passes the limit."""
    if max_memory_gb is None:
        return
    limit_kb = max_memory_gb * 1024 * 1024
    page_kb = os.sysconf("SC_PAGE_SIZE") / 1024

    def watch() -> None:
        while True:
            with open("/proc/self/statm") as handle:
                rss_kb = int(handle.read().split()[1]) * page_kb
            if rss_kb > limit_kb:
                os._exit(MEMORY_EXIT_CODE)
            time.sleep(0.05)

    threading.Thread(target=watch, name="mbbench-memory-watchdog", daemon=True).start()


# ---------------------------------------------------------------------------- ray
def _run_ray(func, jobs, max_memory_gb) -> Iterator[Any]:
    try:
        import ray
    except ImportError:
        raise MbbenchError("backend 'ray' needs Ray: pip install 'mbbench[ray]'") from None
    if not ray.is_initialized():
        ray.init(ignore_reinit_error=True, log_to_driver=False)  # RAY_ADDRESS or a local Ray
    # No retries: a job whose worker dies is reported, as with loky, not silently rerun.
    remote = ray.remote(max_retries=0)(_ray_call)
    refs = {remote.remote(func, job, max_memory_gb): job for job in jobs}
    while refs:
        done, _ = ray.wait(list(refs), num_returns=1)
        for ref in done:
            job = refs.pop(ref)
            try:
                yield ray.get(ref)
            except (ray.exceptions.WorkerCrashedError, ray.exceptions.OutOfMemoryError) as exc:
                yield Crashed(job, f"Ray worker died before returning ({type(exc).__name__})")


def _ray_call(func, job, max_memory_gb):
    _start_watchdog(max_memory_gb)
    return func(job)
