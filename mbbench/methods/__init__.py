"""Clustering methods: the plugin contract, the registry, and the paper's method."""

from mbbench.methods.base import ClusteringMethod
from mbbench.methods.registry import available_methods, get_method, make_method, register_method

__all__ = ["ClusteringMethod", "available_methods", "get_method", "make_method", "register_method"]
