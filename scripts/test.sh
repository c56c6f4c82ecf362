#!/usr/bin/env bash
# Set up .venv (scripts/setup.sh) and run the one test command (scripts/check.sh) in it: lint,
# import contracts and the whole test suite, slow integration tests included.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
PATH="$PWD/.venv/bin:$PATH" exec bash scripts/check.sh "$@"
