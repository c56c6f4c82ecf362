"""Where the published board lives in a checkout: the folders ``mbbench leaderboard`` and
``mbbench analyze`` write by default, and the board links to. A light module of its own, so
the command line can name these defaults without importing the board's dependencies."""

from __future__ import annotations

#: the published board (its README.md and figures)
BOARD_FOLDER = "leaderboard"
#: the results stores the board is rendered from
RESULTS_FOLDER = f"{BOARD_FOLDER}/results"
#: ``mbbench analyze``'s figures and CSVs, relative to the board
ANALYSES_FOLDER = "analyses"
