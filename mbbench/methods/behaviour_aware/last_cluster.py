"""Step 5 (section 5.3, appendix E.2): is the cluster just extracted the last one?

After the final round of a cluster the probabilities of the remaining trajectories show a
high mode (the cluster) and, while other behaviours remain, a lower mode. The cluster is the
last when no valley separates a lower mode, or when the lower mode holds fewer trajectories
than ``last_cluster_share`` of the whole dataset (the paper: 0.1-2%) or fewer than ``g`` (the
next Monte-Carlo search needs g trajectories; on small datasets the share alone would let the
loop peel off clusters of a few trajectories). The remainder then joins the last cluster, so
every trajectory gets a label.
"""

from __future__ import annotations


def is_last_cluster(
    threshold: float | None, n_lower: int, n_total: int, last_cluster_share: float,
    min_lower: int = 0,
) -> bool:
    """True when there is no lower mode, or it is smaller than the share (or ``min_lower``)."""
    return threshold is None or n_lower < max(last_cluster_share * n_total, min_lower)
