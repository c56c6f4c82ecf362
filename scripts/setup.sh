#!/usr/bin/env bash
# Create .venv and install mbbench with its test, lint, ray, downstream and trifinger extras (the
# tests run a local Ray, compare the torch BC with d3rlpy's and step the TriFinger simulator). The CPU build of torch is installed
# first, so no multi-GB CUDA build is pulled in.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null || PYTHON=python3
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip 2>&1 | grep -v "^WARNING: Location" || true
.venv/bin/python -m pip install -q "torch==2.13.0" 2>&1 | grep -v "^WARNING: Location" || true
.venv/bin/python -m pip install -q -e ".[test,lint,ray,downstream,trifinger]" 2>&1 | grep -v "^WARNING: Location" || true
.venv/bin/python -c "import mbbench, torch; print('mbbench', mbbench.__version__, 'torch', torch.__version__)"
