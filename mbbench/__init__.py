"""mbbench: a reproducible benchmark for clustering multi-behaviour offline RL datasets.

``import mbbench`` stays light (numpy only): the evaluator and the storage layer, which pull in
scikit-learn, torch, Minari and Gymnasium, load on first use of :func:`evaluate` or
:func:`load_dataset`.
"""

from typing import Any

from mbbench.data import Trajectories
from mbbench.methods import ClusteringMethod, register_method

__all__ = ["ClusteringMethod", "Trajectories", "evaluate", "load_dataset", "register_method"]
__version__ = "0.1.0"

_LAZY = {"evaluate": "mbbench.evaluation.evaluate", "load_dataset": "mbbench.catalog"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'mbbench' has no attribute {name!r}")
