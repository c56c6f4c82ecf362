"""mbbench: a reproducible benchmark for clustering multi-behaviour offline RL datasets."""

from mbbench.benchmark.evaluate import evaluate
from mbbench.catalog import load_dataset
from mbbench.data import Trajectories
from mbbench.methods import ClusteringMethod, register_method

__all__ = ["ClusteringMethod", "Trajectories", "evaluate", "load_dataset", "register_method"]
__version__ = "0.1.0"
