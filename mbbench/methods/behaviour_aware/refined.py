"""``behaviour-aware-refined``: the paper's extraction, then the policy refinement of
:mod:`mbbench.methods.blocks.refinement` (absorb, reassign, split, merge), which fixes the
clusters and their number. It estimates K and is never told it. An extraction that finds a
single cluster leaves the refinement's relative line no scale (only the fallback line, which a
split of six behaviours in one cluster did not reach on the toy and on fresh Humanoid), and
one of only clusters too small to be judged leaves no rule that could touch them: the
refinement then starts from ``pg-kmeans-refined``'s TAAT k-means instead."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mbbench.data import Trajectories
from mbbench.methods.behaviour_aware.config import BehaviourAwareConfig
from mbbench.methods.behaviour_aware.method import BehaviourAware
from mbbench.methods.blocks.refinement_config import RefinementConfig


@dataclass
class BehaviourAwareRefined(RefinementConfig, BehaviourAware):
    """Behaviour-aware clustering followed by a policy refinement; estimates K.

    Every hyperparameter of ``behaviour-aware`` (its defaults unchanged, so the extraction is
    the paper's method; documented on ``BehaviourAwareConfig``) and the refinement's
    (documented on ``RefinementConfig``).
    """

    name = "behaviour-aware-refined"
    revision = 4  # 1: a small cluster also joins the large one far nearer it than any other;
    #               2: two small clusters far nearer each other than any larger one join;
    #               3: an extraction of only unjudgeable small clusters restarts from TAAT;
    #               4: a refused 2-means split gets a second proposal, the mixture's cut

    parameter_constraints: ClassVar[dict] = {
        **BehaviourAwareConfig.parameter_constraints,
        **RefinementConfig.parameter_constraints,
    }

    extraction_method: ClassVar[str] = BehaviourAware.name

    def fit_predict(self, data, n_clusters=None, seed=0):
        return self.continue_from_extraction(data, super().fit_predict(data, n_clusters, seed),
                                             seed)

    def extraction_params(self) -> dict:
        """behaviour-aware's hyperparameters as this instance sets them."""
        return {name: getattr(self, name) for name in BehaviourAware.param_defaults()
                if name not in BehaviourAware.runtime_params}

    def continue_from_extraction(self, data: Trajectories, extracted: np.ndarray,
                                 seed: int = 0) -> np.ndarray:
        """The refinement of an extraction's labels, restarted from the TAAT k-means where the
        extraction gives it nothing to judge by (:meth:`nothing_to_judge`)."""
        if self.nothing_to_judge(extracted):
            extracted = self.taat_start(data, seed)
        return self.refine(data, extracted, seed)
