"""Analyses of multi-behaviour datasets: the paper's (:mod:`.paper`, written by
:mod:`.report`), as reproducible figures and the tables behind them."""
