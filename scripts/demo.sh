#!/usr/bin/env bash
# Set up (scripts/setup.sh), then the main job: every registered method on the built-in toy
# datasets (mixed, imbalanced, noisy), printing the leaderboard.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MPLBACKEND=Agg
.venv/bin/mbbench demo "$@"
