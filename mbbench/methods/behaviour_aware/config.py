"""Every hyperparameter of the behaviour-aware clustering, in the order the algorithm runs.

Fields are named after the paper's symbols where it has them (z, g, g2_share,
last_cluster_share); defaults are the paper's text where it gives a value. Every setting that
can change the labels is a field, so every result row records it; ``parameter_constraints``
checks them all before the seed search starts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from mbbench.features import TAAT_KINDS
from mbbench.methods.constraints import NONE, POSITIVE_INT, Interval, OfType, Options

_SHARE = [Interval(float, 0, 1)]


@dataclass
class BehaviourAwareConfig:
    """Hyperparameters of the behaviour-aware clustering (section 5).

    Parameters
    ----------
    feature : str
        Step 1 (section 4.2, appendix G). TAAT kind: "mean" (eq. 3), "geomean" (eq. 9) or
        "std-l1" (the authors' public code).
    z : int
        Step 2 (section 5.1). Monte-Carlo subsets drawn (paper: 10^6).
    g : int
        Trajectories per subset (paper: 6).
    g2_share : float
        Seed size: the g2 TAATs nearest the best subset's centroid, as a share of all
        trajectories of the dataset (paper: 2-6%).
    n_members : int
        Step 3 (section 5.2). Bagged classifiers; each bootstraps the seed trajectories.
    hidden, layers : int
        Hidden units per layer and hidden layers of each classifier.
    lr : float
        Adam learning rate.
    batch_size : int
        Positives per member and step (as many negatives).
    train_steps : int
        Gradient steps of a fresh classifier.
    warm_start : bool
        Later rounds of a cluster continue from the last classifier for ``warm_steps`` steps
        (False: every round starts fresh, as Algorithm 1).
    warm_steps : int
        Gradient steps of a warm-started round.
    block_steps : int
        Gradient steps whose random batches are drawn in one vectorised call (changes the
        order of random draws, hence the labels, not the algorithm).
    mixed_share, half_random_share, random_share : float
        Shares of the negatives of kind (a) seed states/actions x unlabelled ones, (b) uniform
        states or actions x real ones, (c) uniform pairs.
    eval_rows : int
        Rows of each class in the out-of-bag estimate of a member's balanced accuracy.
    vote_weight_floor : float
        A member's vote weight is max(balanced accuracy - 0.5, this).
    steps_per_trajectory : int
        Step 4 (section 5.2.3, appendix E.1). Steps sampled per trajectory for its
        probability (0: all steps).
    threshold : str
        "kde" (paper's text) or "poly" (public code: a polynomial fit of a histogram).
    threshold_grid : int
        Points on [0, 1] at which the density curve is evaluated.
    kde_bandwidth : float
        KDE bandwidth as a multiple of Scott's rule (the paper gives none).
    poly_bins, poly_degree : int
        Histogram bins and polynomial degree of ``threshold="poly"`` (public code: 100, 8).
    valley : str
        Which local minimum: "rightmost" (largest probability value) or "deepest".
    min_valley_depth : float
        A minimum counts if it is this much (share of the curve's maximum) below the peaks
        around it.
    unimodal_join_median : float
        With no valley, every remaining trajectory joins the cluster when the median
        probability exceeds this; otherwise only the seed set stays.
    max_rounds : int
        Semi-supervised rounds per cluster at most.
    tolerance : float
        Converged when at most this share of the remaining trajectories changed membership.
    last_cluster_share : float
        Step 5 (section 5.3, appendix E.2). Stop when the lower mode holds fewer trajectories
        than this share of the dataset (paper: 0.1-2%), or fewer than g.
    max_clusters : int
        Safety bound on K.
    device : str
        Torch device; "auto" uses a GPU when one is present. Does not change the labels'
        meaning and is not part of a result's identity.
    diagnostics : str or None
        Folder for per-round histograms and a JSON trace (not part of a result's identity).
    """

    # Step 1, feature
    feature: str = "mean"
    # Step 2, seed set
    z: int = 1_000_000
    g: int = 6
    g2_share: float = 0.04
    # Step 3, PU filter
    n_members: int = 5
    hidden: int = 128
    layers: int = 2
    lr: float = 1e-3
    batch_size: int = 256
    train_steps: int = 300
    warm_start: bool = True
    warm_steps: int = 100
    block_steps: int = 25
    mixed_share: float = 0.5
    half_random_share: float = 0.3
    random_share: float = 0.2
    eval_rows: int = 2048
    vote_weight_floor: float = 1e-3
    # Step 4, filtering
    steps_per_trajectory: int = 64
    threshold: str = "kde"
    threshold_grid: int = 512
    kde_bandwidth: float = 1.0
    poly_bins: int = 100
    poly_degree: int = 8
    valley: str = "rightmost"
    min_valley_depth: float = 0.02
    unimodal_join_median: float = 0.5
    max_rounds: int = 6
    tolerance: float = 0.01
    # Step 5, last cluster
    last_cluster_share: float = 0.01
    max_clusters: int = 20
    # Running
    device: str = "auto"
    diagnostics: str | None = None

    runtime_params: ClassVar[tuple[str, ...]] = ("device", "diagnostics")
    parameter_constraints: ClassVar[dict] = {
        "feature": [Options(TAAT_KINDS)],
        "z": POSITIVE_INT,
        "g": [Interval(int, 2)],
        "g2_share": [Interval(float, 0, 1, closed="right")],
        "n_members": POSITIVE_INT,
        "hidden": POSITIVE_INT,
        "layers": POSITIVE_INT,
        "lr": [Interval(float, 0, closed="neither")],
        "batch_size": POSITIVE_INT,
        "train_steps": POSITIVE_INT,
        "warm_start": [OfType(bool)],
        "warm_steps": POSITIVE_INT,
        "block_steps": POSITIVE_INT,
        "mixed_share": _SHARE,
        "half_random_share": _SHARE,
        "random_share": _SHARE,
        "eval_rows": POSITIVE_INT,
        "vote_weight_floor": [Interval(float, 0, 0.5, closed="right")],
        "steps_per_trajectory": [Interval(int, 0)],
        "threshold": [Options(("kde", "poly"))],
        "threshold_grid": [Interval(int, 3)],
        "kde_bandwidth": [Interval(float, 0, closed="neither")],
        "poly_bins": [Interval(int, 2)],
        "poly_degree": POSITIVE_INT,
        "valley": [Options(("rightmost", "deepest"))],
        "min_valley_depth": _SHARE,
        "unimodal_join_median": _SHARE,
        "max_rounds": POSITIVE_INT,
        "tolerance": _SHARE,
        "last_cluster_share": _SHARE,
        "max_clusters": POSITIVE_INT,
        "device": [OfType(str)],
        "diagnostics": [OfType(str), NONE],
    }
