"""mbbench: a reproducible benchmark for clustering multi-behaviour offline RL datasets."""

from mbbench.catalog import load_dataset
from mbbench.data import Trajectories

__all__ = ["Trajectories", "load_dataset"]
__version__ = "0.1.0"
