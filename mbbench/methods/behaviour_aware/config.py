"""Every hyperparameter of the behaviour-aware clustering, in the order the algorithm runs.

Fields are named after the paper's symbols where it has them (z, g, g2_share,
last_cluster_share); defaults are the paper's text where it gives a value.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class BehaviourAwareConfig:
    # Step 1, feature (section 4.2, appendix G)
    feature: str = "mean"  # TAAT kind: "mean" (eq. 3), "geomean" (eq. 9), "std-l1" (public code)
    # Step 2, seed set (section 5.1)
    z: int = 1_000_000  # Monte-Carlo subsets drawn (paper: 10^6)
    g: int = 6  # trajectories per subset (paper: 6)
    g2_share: float = 0.04  # seed size: the g2 TAATs nearest the centroid, as a share of all
    #                         trajectories of the dataset (paper: 2-6%)
    # Step 3, PU filter (section 5.2)
    n_members: int = 5  # bagged classifiers; each bootstraps the seed trajectories
    hidden: int = 128  # hidden units per layer of each classifier
    layers: int = 2  # hidden layers
    lr: float = 1e-3  # Adam learning rate
    batch_size: int = 256  # positives per member and step (as many negatives)
    train_steps: int = 300  # gradient steps of a fresh classifier
    warm_start: bool = True  # later rounds of a cluster continue from the last classifier...
    warm_steps: int = 100  # ...for this many steps (False: every round starts fresh)
    mixed_share: float = 0.5  # negatives of kind (a): seed states/actions x unlabelled ones
    half_random_share: float = 0.3  # kind (b): uniform states or actions x real ones
    random_share: float = 0.2  # kind (c): uniform states x uniform actions
    # Step 4, filtering (section 5.2.3, appendix E.1)
    steps_per_trajectory: int = 64  # steps sampled per trajectory for its probability (0: all)
    threshold: str = "kde"  # "kde" (paper text) or "poly" (public code: degree-8 fit of a
    #                         100-bin histogram)
    kde_bandwidth: float = 1.0  # KDE bandwidth as a multiple of Scott's rule (the paper gives
    #                            none; smaller values find valleys in smaller samples)
    valley: str = "rightmost"  # which local minimum: "rightmost" (largest probability value)
    #                            or "deepest" (lowest density)
    min_valley_depth: float = 0.02  # a minimum counts if it is this much (share of the curve's
    #                                 maximum) below the peaks around it
    max_rounds: int = 6  # semi-supervised rounds per cluster at most
    tolerance: float = 0.01  # converged when at most this share of the remaining trajectories
    #                          changed membership in a round
    # Step 5, last cluster (section 5.3, appendix E.2)
    last_cluster_share: float = 0.01  # stop when the lower mode holds fewer trajectories than
    #                                   this share of the dataset (paper: 0.1-2%), or fewer
    #                                   than g (too few to seed another cluster)
    max_clusters: int = 20  # safety bound on K
    # Running
    device: str = "auto"  # torch device; "auto" uses a GPU when one is present
    diagnostics: str | None = None  # folder for per-round histograms and a JSON trace
