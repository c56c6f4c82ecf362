#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the whole test suite, slow integration tests included.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MPLBACKEND=Agg
set +e
# two test processes: the suite is CPU-bound and single-threaded per test, so on the 2 cores of
# CI this nearly halves its time; loadgroup keeps a module that shares one costly fixture
# (xdist_group) on one worker; a later -n in "$@" overrides it (-n 0: one process)
.venv/bin/python -m pytest -ra -n 2 --dist loadgroup "$@"
status=$?
set -e
if [ "$status" -eq 5 ]; then
  echo "pytest collected no tests: failing" >&2
  exit 1
fi
exit "$status"
