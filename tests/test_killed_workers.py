"""A worker killed by the OS (or by a memory limit) is one failed row; the run goes on."""

import os
import signal

import numpy as np
import pytest

from mbbench.errors import MbbenchError
from mbbench.evaluation.clustering import run_clustering
from mbbench.evaluation.results import ResultStore
from mbbench.methods import ClusteringMethod
from mbbench.parallel import (
    MEMORY_EXIT_CODE,
    Crashed,
    completed,
    describe_crash,
    memory_stop_limit,
    run_parallel,
)

pytestmark = pytest.mark.slow  # worker processes are started and killed


class KillsItsWorker(ClusteringMethod):
    """Dies the way an out-of-memory kill looks from outside: SIGKILL, no exception."""

    name = "kills-its-worker"

    def fit_predict(self, data, n_clusters=None, seed=0):
        os.kill(os.getpid(), signal.SIGKILL)


class EatsMemory(ClusteringMethod):
    name = "eats-memory"

    def fit_predict(self, data, n_clusters=None, seed=0):
        hog = [np.ones(64 * 1024 * 1024 // 8) for _ in range(40)]  # 40 x 64 MB, touched
        return np.zeros(data.n_episodes + 0 * len(hog), dtype=int)


def test_a_killed_worker_is_a_failed_row_and_a_rerun_retries_only_it(tmp_path):
    results = tmp_path / "r.jsonl"
    rows = run_clustering([KillsItsWorker, "kmeans-taat", "gmm-bic-taat"], ["toy", "toy-noisy"],
                         [0], results=results, workers=2, progress=False)
    by_key = {(r.method, r.dataset): r for r in rows}
    assert len(rows) == 6
    for dataset in ("mbbench/toy/default-mixed-v0", "mbbench/toy/default-noisy-v0"):
        killed = by_key["kills-its-worker", dataset]
        assert killed.status == "failed"
        assert "worker killed by signal 9 (SIGKILL), probably out of memory" in killed.error
        assert by_key["kmeans-taat", dataset].ok and by_key["gmm-bic-taat", dataset].ok
    assert len(ResultStore(results).read()) == 6  # every row written, the failed ones too
    again = run_clustering([KillsItsWorker, "kmeans-taat", "gmm-bic-taat"], ["toy", "toy-noisy"],
                          [0], results=results, workers=2, progress=False)
    assert sorted(r.method for r in again if not r.cached) == ["kills-its-worker"] * 2


def test_the_memory_limit_stops_a_runaway_job_before_the_os_does(tmp_path):
    results = tmp_path / "r.jsonl"
    rows = run_clustering([EatsMemory, "kmeans-taat"], ["toy"], [0], results=results, workers=1,
                         max_memory_gb=1.0, progress=False)
    by_method = {r.method: r for r in rows}
    assert "passed --max-memory 1 GB" in by_method["eats-memory"].error
    assert by_method["kmeans-taat"].ok
    # a rerun under the same, a lower or no limit would be stopped again: nothing is rerun
    for limit in (1.0, 0.5, None):
        again = run_clustering([EatsMemory, "kmeans-taat"], ["toy"], [0], results=results,
                              workers=1, max_memory_gb=limit, progress=False)
        assert all(r.cached for r in again) and len(ResultStore(results).read()) == 2
    # --force reruns it (under a limit, so that it is stopped again, not the test)
    forced = run_clustering([EatsMemory], ["toy"], [0], results=results, workers=1,
                            max_memory_gb=1.0, force=True, progress=False)
    assert not forced[0].cached and len(ResultStore(results).read()) == 3


def test_only_a_higher_memory_limit_retries_a_job_it_stopped():
    from mbbench.evaluation.clustering import _stopped_again
    from mbbench.evaluation.rows import ResultRow

    class Stopped(Exception):
        def __str__(self):
            return f"A worker terminated abruptly (EXIT({MEMORY_EXIT_CODE}))"

    reason = describe_crash(Stopped(), 2.5)
    assert memory_stop_limit(reason) == 2.5
    assert memory_stop_limit("worker killed by signal 9 (SIGKILL)") is None
    row = ResultRow(method="m", dataset="d", seed=0, status="failed", error=reason)
    assert _stopped_again(row, 2.5) and _stopped_again(row, 1.0)
    assert _stopped_again(row, None)  # no limit: the OS would stop it, so it is kept too
    assert not _stopped_again(row, 6.0)  # a higher limit retries it


def _square_or_die(x):
    if x == 3:
        os.kill(os.getpid(), signal.SIGKILL)
    return x * x


def test_the_runner_isolates_the_culprit_among_jobs_in_flight():
    out = list(run_parallel(_square_or_die, list(range(8)), workers=2, progress=False))
    crashed = [r for r in out if isinstance(r, Crashed)]
    assert sorted(r for r in out if not isinstance(r, Crashed)) == [0, 1, 4, 16, 25, 36, 49]
    assert [c.job for c in crashed] == [3] and "signal 9" in crashed[0].reason
    with pytest.raises(MbbenchError, match=r"squares: job 3: worker killed by signal 9.*1 job"):
        list(completed(run_parallel(_square_or_die, list(range(5)), workers=2, progress=False),
                       "squares", lambda job: f"job {job}"))


def test_crash_reasons_name_the_signal_or_exit_code():
    assert "signal 11 (SIGSEGV)" in describe_crash(RuntimeError("codes are {SIGSEGV(-11)}"))
    assert "exited with code 3" in describe_crash(RuntimeError("codes are {EXIT(3)}"))
    assert "--max-memory 2 GB" in describe_crash(RuntimeError("{EXIT(86)}"), 2.0)


def test_a_terminated_run_leaves_no_worker_behind(tmp_path):
    """SIGTERM to `mbbench run` stops its workers too, not only the driver."""
    import subprocess
    import sys
    import time
    from pathlib import Path

    script = (
        "import sys, time, numpy as np\n"
        "from mbbench.methods import ClusteringMethod, register_method\n"
        "from mbbench.cli import main\n"
        "@register_method\n"
        "class Forever(ClusteringMethod):\n"
        "    name = 'forever'\n"
        "    def fit_predict(self, data, n_clusters=None, seed=0):\n"
        "        time.sleep(300)\n"
        "sys.exit(main(['run', '--method', 'forever', '--dataset', 'toy', '--seeds', '2',\n"
        f"               '--workers', '2', '--quiet', '--results', r'{tmp_path / 'r.jsonl'}']))\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script])

    def children() -> set[int]:
        tasks = Path(f"/proc/{proc.pid}/task")
        found = set()
        for task in tasks.iterdir() if tasks.exists() else ():
            text = (task / "children").read_text().split()
            found |= {int(p) for p in text}
        return found

    deadline = time.monotonic() + 60
    while len(children()) < 2 and time.monotonic() < deadline:
        time.sleep(0.5)
    workers = children()
    assert len(workers) >= 2, "the workers never started"
    time.sleep(3)  # the jobs are running
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 130
    deadline = time.monotonic() + 15
    while any(Path(f"/proc/{pid}").exists() for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.5)
    alive = [pid for pid in workers if Path(f"/proc/{pid}").exists()
             and "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()]
    assert not alive, f"workers {alive} outlived the run"



def test_a_worker_exit_loky_misses_is_found_after_a_grace_period(monkeypatch):
    """Loky's manager thread once missed a stopped worker's exit and the run waited forever;
    the runner's own check finds a dead worker loky has not taken out of its pool."""
    from types import SimpleNamespace

    import mbbench.parallel as parallel

    monkeypatch.setattr(parallel, "_GRACE_S", 0.3)

    def pool(*codes):
        return SimpleNamespace(_processes={pid: SimpleNamespace(exitcode=code)
                                           for pid, code in enumerate(codes)})

    class Future:
        def __init__(self, done: bool):
            self.done = lambda: done

    pending = {Future(done=False): "job"}
    assert parallel._unnoticed_exit(pool(None, MEMORY_EXIT_CODE), pending) == MEMORY_EXIT_CODE
    assert memory_stop_limit(parallel.describe_exit(MEMORY_EXIT_CODE, 1.0)) == 1.0
    assert parallel._unnoticed_exit(pool(None, None), pending) is None  # all alive
    assert parallel._unnoticed_exit(pool(0, None), pending) is None  # an idle worker's exit
    finished = {Future(done=True): "job"}
    assert parallel._unnoticed_exit(pool(-9), finished) is None  # loky reported it after all
