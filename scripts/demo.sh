#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the main job on the built-in toy dataset.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MPLBACKEND=Agg
.venv/bin/mbbench info toy
