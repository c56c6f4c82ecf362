"""The refinement's hyperparameters, shared by every method that ends with it
(``behaviour-aware-refined``, ``pg-kmeans-refined``): the fields, their constraints and the
call that runs :mod:`.refinement` on a first clustering."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch

from mbbench.atomic import write_json_atomic
from mbbench.data import Trajectories
from mbbench.features import taat
from mbbench.methods.blocks.kmeans import single_thread_kmeans
from mbbench.methods.blocks.refinement import Refinement, RefineSettings
from mbbench.methods.constraints import NONE, POSITIVE_INT, Interval, OfType


@dataclass
class RefinementConfig:
    """Hyperparameters of the policy refinement (docs/refinement.md).

    Parameters
    ----------
    refine_rounds : int
        Absorb-reassign-split-merge rounds at most; it stops at a round that changes nothing.
    refine_pg_rounds : int
        Fit-and-reassign rounds of a Policy-Guided K-means at most.
    refine_steps : int
        Adam steps of the cluster policies per fit-and-reassign round.
    refine_test_steps : int
        Adam steps of the held-out policies behind a split / merge decision.
    refine_hidden : int
        Width of each cluster policy's two hidden layers.
    refine_batch_size : int
        Steps drawn from every cluster per Adam step.
    refine_learning_rate : float
        Adam step size of the cluster policies.
    refine_steps_per_trajectory : int
        Random steps of each trajectory the policies learn from and are judged on (0: all).
    refine_min_sampled_steps : int
        Fewest sampled steps in all: on a dataset of few trajectories the per-trajectory count
        rises to ``ceil(refine_min_sampled_steps / trajectories)``, because a held-out policy
        fit to a few hundred rows overfits and its divergences become close to chance (the
        measurements: docs/refinement.md). 60,000 leaves every dataset of more than 937
        trajectories at ``refine_steps_per_trajectory``; 0 turns the rule off.
    min_cluster, min_cluster_share : int, float
        Fewest trajectories of a cluster, as a count and as a share of the dataset's (the
        larger applies); smaller clusters are dissolved and their trajectories reassigned.
        The share, 3%, is about half the benchmark's smallest behaviour (1/18 of the
        imbalanced variant).
    split_min : int
        Fewest trajectories of each half of a proposed split; on a dataset so small that the
        cluster minimum (``min_cluster``, ``min_cluster_share``) is under it, the cluster
        minimum, so that a behaviour as small as the smallest cluster kept can be split off
        (fresh imbalanced datasets hold 8-trajectory behaviours, which the held-out test
        separates: docs/refinement.md). Half of it is the fewest trajectories of a cluster
        whose own held-out policy judges a merge; smaller ones are judged by the larger
        clusters' policies.
    relative_divergence : float
        Two clusters (or a split's two halves) count as two behaviours when their held-out
        divergence (nats per step and action dimension) is at least this share of the
        divergence to the nearest other cluster: the dataset's own scale of "another
        behaviour" (the measurements behind 0.3: docs/refinement.md).
    merge_divergence, merge_divergence_min : float
        The range of the line's floor: clusters closer than the floor always count as one
        behaviour. A round's floor is ``relative_divergence`` of the median divergence between
        its clusters, within this range: it comes down only where every behaviour is close to
        the others (the noisy toy's nearest are 0.022-0.050 apart, one behaviour's halves at
        most about 0.016), and stays at the top where most clusters are far apart, so that
        fragments of one behaviour (Hammer's fresh noisy data: 0.02-0.06 apart) still join
        (docs/refinement.md).
    split_divergence : float
        The line where there is no other cluster to take a scale from (a split of the only
        cluster).
    support_weighted : bool
        Judge two clusters on the states both cover: each held-out step weighted by the
        overlap of the two clusters' state densities (a state classifier's odds), so that one
        behaviour whose episodes end in two regions of the state space stays one. False: the
        unweighted test, with which the board's earlier rows were made (docs/refinement.md).
    initial_clusters : int
        K of the TAAT k-means a refinement starts from when it has no first clustering to
        refine: ``pg-kmeans-refined`` always, ``behaviour-aware-refined`` where the extraction
        finds a single cluster (which leaves the relative line no scale). Above any number of
        behaviours expected (the benchmark's datasets hold 6); the merges bring it down.
    refine_shared_trunk : bool
        The cluster policies share one MLP trunk and differ in a linear head each (and their
        log standard deviations). Separate networks let a large cluster's policy, which
        learns its features from more trajectories, explain a small cluster's held-out
        actions better than the small cluster's own policy does, so the held-out test read
        two behaviours as one (Humanoid's and Ant's fresh data, docs/refinement.md). With
        the features learned from every cluster, the heads differ by behaviour, not by data.
        False: a network per cluster, as the board's earlier rows were made.
    small_pairs : bool
        Two small clusters (under half of ``split_min``) that no larger cluster explains join
        where each one's deficit under the other's policy is under ``relative_divergence`` of
        its deficit under the nearest larger cluster: fragments of one behaviour that has no
        larger cluster to dissolve into (Door's and Hammer's fresh imbalanced data,
        docs/refinement.md). False: small clusters are judged against the larger ones only,
        as the board's revision-1 rows were made.
    mixture_second_cut : bool
        A cluster whose split by the TAAT 2-means is refused is proposed once more, cut by
        a two-component diagonal Gaussian mixture of its TAATs instead (gmm-bic-taat's model
        at K 2), and split where those halves reach the line. TriFinger's two pinches differ
        in a few features that the 2-means cut crosses, and the weak twins of Ant's and
        Humanoid's imbalanced data in features the mixture alone does not weigh, so neither
        cut serves alone (docs/refinement.md, "Revision 4"). False: the
        2-means cut alone.
    diagnostics : str or None
        Folder for ``refinement.json``: every round's decisions and their evidence.
    """

    refine_rounds: int = 4
    refine_pg_rounds: int = 4
    refine_steps: int = 150
    refine_test_steps: int = 400
    refine_hidden: int = 64
    refine_batch_size: int = 256
    refine_learning_rate: float = 1e-3
    refine_steps_per_trajectory: int = 64
    refine_min_sampled_steps: int = 60_000
    min_cluster: int = 5
    min_cluster_share: float = 0.03
    split_min: int = 20
    split_divergence: float = 0.12
    merge_divergence: float = 0.04
    merge_divergence_min: float = 0.02
    relative_divergence: float = 0.3
    support_weighted: bool = True
    initial_clusters: int = 12
    refine_shared_trunk: bool = True
    small_pairs: bool = True
    mixture_second_cut: bool = True
    diagnostics: str | None = None

    parameter_constraints: ClassVar[dict] = {
        "refine_rounds": POSITIVE_INT,
        "refine_pg_rounds": POSITIVE_INT,
        "refine_steps": POSITIVE_INT,
        "refine_test_steps": POSITIVE_INT,
        "refine_hidden": POSITIVE_INT,
        "refine_batch_size": POSITIVE_INT,
        "refine_learning_rate": [Interval(float, 0, closed="neither")],
        "refine_steps_per_trajectory": [Interval(int, 0)],
        "refine_min_sampled_steps": [Interval(int, 0)],
        "min_cluster": [Interval(int, 2)],
        "min_cluster_share": [Interval(float, 0, 1)],
        "split_min": [Interval(int, 2)],
        "split_divergence": [Interval(float, 0, closed="neither")],
        "merge_divergence": [Interval(float, 0, closed="neither")],
        "merge_divergence_min": [Interval(float, 0, closed="neither")],
        "relative_divergence": [Interval(float, 0, closed="neither")],
        "support_weighted": [OfType(bool)],
        "initial_clusters": POSITIVE_INT,
        "refine_shared_trunk": [OfType(bool)],
        "small_pairs": [OfType(bool)],
        "mixture_second_cut": [OfType(bool)],
        "diagnostics": [OfType(str), NONE],
    }

    def taat_start(self, data: Trajectories, seed: int = 0) -> np.ndarray:
        """A first clustering from nothing: k-means of the TAATs with ``initial_clusters``."""
        return single_thread_kmeans(taat(data), min(self.initial_clusters, data.n_episodes),
                                    10, seed)

    @property
    def judge_min(self) -> float:
        """Fewest trajectories of a cluster whose own held-out policy judges a merge: half of
        ``split_min`` (the held-out half then learns from at least ``split_min / 4``)."""
        return self.split_min / 2

    def nothing_to_judge(self, first: np.ndarray) -> bool:
        """Whether a first clustering gives the refinement nothing to judge by: a single
        cluster (the relative line has no other to take its scale from), or only clusters
        under :attr:`judge_min` trajectories, too small for a held-out policy of their own,
        with no larger cluster whose policies could judge them. TriFinger's extraction can
        return just its seed subsets (ten clusters of 6-8 episodes on Lift's pair), and every
        rule then leaves them as they are (docs/refinement.md)."""
        sizes = np.unique(first, return_counts=True)[1]
        return sizes.size == 1 or bool(sizes.max() < self.judge_min)

    def refine(self, data: Trajectories, first: np.ndarray, seed: int = 0) -> np.ndarray:
        """The refinement alone, from given labels (an extraction's, or any clustering's)."""
        rng = np.random.default_rng([seed, 1])  # its own stream: the first clustering's is kept
        generator = torch.Generator().manual_seed(int(rng.integers(2**62)))
        refinement = Refinement(data, self.settings(data.n_episodes), rng, generator)
        labels = refinement.run(np.asarray(first, dtype=np.int64))
        if self.diagnostics:
            write_json_atomic(Path(self.diagnostics) / "refinement.json",
                              {"extracted_k": int(np.unique(first).size),
                               "refined_k": int(np.unique(labels).size),
                               "decisions": refinement.log})
        return labels

    def sampled_steps_per_trajectory(self, n_episodes: int) -> int:
        """Sampled steps per trajectory: the configured count, raised on small datasets until
        the sample holds ``refine_min_sampled_steps`` (0, every step, stays 0)."""
        if self.refine_steps_per_trajectory == 0:
            return 0
        floor = -(-self.refine_min_sampled_steps // max(n_episodes, 1))
        return max(self.refine_steps_per_trajectory, floor)

    def settings(self, n_episodes: int) -> RefineSettings:
        """The refinement's settings for a dataset of ``n_episodes`` trajectories."""
        min_cluster = max(self.min_cluster, int(np.ceil(self.min_cluster_share * n_episodes)))
        return RefineSettings(
            rounds=self.refine_rounds, pg_rounds=self.refine_pg_rounds,
            steps=self.refine_steps, test_steps=self.refine_test_steps,
            hidden=self.refine_hidden, batch_size=self.refine_batch_size,
            learning_rate=self.refine_learning_rate,
            steps_per_trajectory=self.sampled_steps_per_trajectory(n_episodes),
            min_cluster=min_cluster, split_min=min(self.split_min, min_cluster),
            judge_min=self.judge_min, split_divergence=self.split_divergence,
            merge_divergence=self.merge_divergence,
            merge_divergence_min=self.merge_divergence_min,
            relative_divergence=self.relative_divergence,
            support_weighted=self.support_weighted, shared_trunk=self.refine_shared_trunk,
            small_pairs=self.small_pairs, mixture_second_cut=self.mixture_second_cut)
