"""One runner for every fan-out in mbbench (methods x datasets x seeds, tasks x seeds).

Jobs go through joblib: ``workers=1`` runs them in this process, ``workers=N`` in N loky worker
processes, and ``backend="ray"`` hands the same jobs to Ray's joblib backend (a local Ray, or
the cluster named by ``RAY_ADDRESS``) when the ``ray`` extra is installed. Results are yielded
as they complete so that callers can store them at once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from joblib import Parallel, delayed, parallel_config
from tqdm.auto import tqdm

from mbbench.errors import MbbenchError

T = TypeVar("T")
BACKENDS = ("loky", "ray")


def run_parallel(
    func: Callable[[T], Any],
    jobs: Sequence[T],
    workers: int = 1,
    backend: str = "loky",
    progress: bool = True,
    desc: str = "jobs",
) -> Iterator[Any]:
    """Yield ``func(job)`` for every job, in completion order."""
    if workers < 1:
        raise MbbenchError(f"--workers must be >= 1, got {workers}")
    if backend not in BACKENDS:
        raise MbbenchError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
    if backend == "ray":
        _register_ray()
    bar = tqdm(total=len(jobs), desc=desc, disable=not progress, leave=False)
    try:
        if workers == 1 and backend == "loky":
            for job in jobs:
                yield func(job)
                bar.update()
            return
        with parallel_config(backend=backend, n_jobs=workers if backend == "loky" else -1):
            parallel = Parallel(return_as="generator_unordered")
            for result in parallel(delayed(func)(job) for job in jobs):
                yield result
                bar.update()
    finally:
        bar.close()


def _register_ray() -> None:
    try:
        import ray
        from ray.util.joblib import register_ray
    except ImportError:
        raise MbbenchError(
            "backend 'ray' needs Ray: pip install 'mbbench[ray]'"
        ) from None
    register_ray()
    if not ray.is_initialized():
        ray.init(ignore_reinit_error=True)  # honours RAY_ADDRESS; else starts a local Ray
