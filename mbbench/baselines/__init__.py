"""Baselines: the paper's four (section 6.1) and simple model-selection methods.

Registered names: ``kmeans-actions``, ``kmeans-transitions``, ``kmeans-taat``, ``dbscan-taat``
(the paper's), ``gmm-bic-taat`` and ``hdbscan-taat`` (estimate K by model selection / density).
"""
