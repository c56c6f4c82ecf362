#!/usr/bin/env bash
# The one test command, in whatever environment runs it (scripts/test.sh's .venv, or tox's):
# ruff, then the whole test suite on two processes (slow tests included; the import contracts
# are one of its tests, tests/test_architecture.py).
# Extra arguments go to pytest (for example -m "not slow", or -n 0 for one process).
set -euo pipefail
cd "$(dirname "$0")/.."
export MPLBACKEND=Agg
python -m ruff check mbbench tests perf
set +e
# two test processes: the suite is CPU-bound and single-threaded per test, so on the 2 cores of
# CI this nearly halves its time; loadgroup keeps a module that shares one costly fixture
# (xdist_group) on one worker; a later -n in "$@" overrides it (-n 0: one process)
python -m pytest -ra -n 2 --dist loadgroup "$@"
status=$?
set -e
if [ "$status" -eq 5 ]; then
  echo "pytest collected no tests: failing" >&2
  exit 1
fi
exit "$status"
