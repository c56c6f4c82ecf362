"""The refinement of ``behaviour-aware-refined``: fix the extraction's clusters, and K, by the
clusters' policies (one Gaussian behaviour-cloning policy per cluster,
:mod:`mbbench.methods.blocks.cluster_policies`). A round:

1. **Absorb.** Clusters under ``min_cluster`` trajectories (the larger of a count and a share
   of the dataset) are dissolved and their trajectories unassigned: too few to learn from.
2. **Reassign.** Policy-Guided K-means from the current clusters: every trajectory moves to the
   cluster whose policy gives its actions the highest mean log-likelihood, to a fixed point.
3. **Merge.** The *held-out divergence* of two clusters: fresh policies learn from a random
   half of each cluster's trajectories; on the other half, the median over i's held-out
   trajectories of how much better i's policy explains them than j's (mean log-density per
   step and action dimension), taken the smaller way round. It is judged on the states both
   clusters cover: every step is weighted by the overlap of the two clusters' state densities
   there (:mod:`mbbench.methods.blocks.state_support`), so one behaviour whose episodes end
   in two regions of the state space does not count as two because each half's policy
   extrapolates badly to the other's states. Clusters closer than their *line*
   join (average linkage of divergence / line, cut at 1). A cluster under ``judge_min``
   trajectories learns too poor a held-out policy to judge by, so it is judged by the others'
   policies instead: it is dissolved, each trajectory to the cluster whose policy explains it
   best, where at least half its trajectories are explained by some larger cluster's policy
   as well as that cluster's own held-out trajectories are (above their ``_EXPLAINED``
   quantile), or where one larger cluster is far nearer it than any other: its *deficit*
   there (how far its median fit falls under that cluster's own held-out median) is under
   ``relative_divergence`` of its deficit under the next one, the relative line read from
   the small cluster's side. Two small clusters that stand join where each is far nearer the
   other than any larger cluster (its deficit under the other's policy under
   ``relative_divergence`` of its deficit under the nearest larger one): fragments of one
   behaviour that no larger cluster holds. Otherwise it stands as a behaviour of its own.
4. **Split.** Every cluster of at least ``2 * split_min`` trajectories is cut in two by a
   2-means of its TAATs, then a Policy-Guided 2-means inside it; a half under ``split_min``
   withdraws the proposal (on a small dataset ``split_min`` is the cluster minimum, so that a
   behaviour as small as the smallest cluster kept can still be split off). A split stands
   where the halves' held-out divergence reaches the line. With ``mixture_second_cut``, a
   cluster whose split is refused is proposed once more, cut by a two-component diagonal
   Gaussian mixture of its TAATs instead of the 2-means (:meth:`Refinement.split_all`). A
   cluster whose split an earlier
   round rejected is not proposed again while its members stay mostly the same
   (``_KEPT_WHOLE_OVERLAP`` of them, by Jaccard index): a reassignment that moves a few
   boundary trajectories does not make a new behaviour.

**The line** between one behaviour and two is relative (:func:`two_behaviour_line`):
``relative_divergence`` of the divergence to the nearest *other* cluster, never under the
round's floor (:func:`line_floor`: ``relative_divergence`` of the median divergence between
clusters, within [``merge_divergence_min``, ``merge_divergence``]); ``split_divergence`` where
there is no other cluster. It is relative because the divergence's scale differs by task; the
measurements behind the defaults are in ``docs/refinement.md``.

Rounds repeat until one neither merges nor splits; if ``rounds`` run out first, a last
reassignment settles the boundaries. Policies learn from, and judge, at most
``steps_per_trajectory`` random steps of each trajectory. Every decision and its evidence go to
``refinement.json`` in the diagnostics folder.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.sparse.csgraph import connected_components
from scipy.spatial.distance import squareform
from sklearn.metrics import adjusted_rand_score

from mbbench.data import Trajectories
from mbbench.features import taat
from mbbench.methods.blocks.cluster_policies import ClusterPolicies, StepSample
from mbbench.methods.blocks.kmeans import single_thread_kmeans
from mbbench.methods.blocks.mixture import VARIANCE_FLOOR, floored_mixture
from mbbench.methods.blocks.state_support import StateSupport, overlap_weight

_NEVER = 1e6  # a divergence no merge threshold reaches
_COVERED = 2.0  # a held-out trajectory's overlap with another cluster, in steps, to count
_FEW_COVERED = 3  # covered trajectories, at least, to judge a pair by its overlap alone
#: a larger cluster's policy explains a small cluster's trajectory when its fit reaches this
#: quantile of the fits of that cluster's own held-out trajectories (one in ten of a
#: cluster's own unseen trajectories fits worse)
_EXPLAINED = 0.1
#: a cluster whose members overlap this much (Jaccard index) with one whose split a round
#: rejected is not proposed again; a merge changes a cluster far more than this (the
#: smallest cluster it can absorb is ``min_cluster``, 3% of the dataset, into one of about
#: 1/6), a reassignment's boundary moves far less
_KEPT_WHOLE_OVERLAP = 0.9


@dataclass(frozen=True, kw_only=True)
class RefineSettings:
    """The refinement's hyperparameters (documented on ``RefinementConfig``)."""

    rounds: int
    pg_rounds: int
    steps: int
    test_steps: int
    hidden: int
    batch_size: int
    learning_rate: float
    steps_per_trajectory: int
    min_cluster: int
    split_min: int
    judge_min: float
    split_divergence: float
    merge_divergence: float
    merge_divergence_min: float
    relative_divergence: float
    support_weighted: bool
    shared_trunk: bool = False
    small_pairs: bool = False
    mixture_second_cut: bool = False


@dataclass
class Refinement:
    """One refinement run: the step sample, the randomness and the decision log."""

    data: Trajectories
    settings: RefineSettings
    rng: np.random.Generator
    generator: torch.Generator
    log: list[dict[str, Any]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.sample = StepSample.of(self.data, self.settings.steps_per_trajectory, self.rng)
        self.taat = taat(self.data)
        self.nearest = np.full(1, np.inf)  # set by every merge, read by the split after it
        self.floor = self.settings.merge_divergence  # likewise
        self.kept_whole: list[np.ndarray] = []  # member sets whose split a round rejected

    def run(self, labels: np.ndarray) -> np.ndarray:
        """Refined labels 0..K-1 for every trajectory, from the extraction's ``labels``."""
        labels = _compact(labels)
        for round_ in range(self.settings.rounds):
            k_in = int(labels.max()) + 1
            reassigned, policies = self.reassign(self.absorb(labels))
            merged, kept = self.merge(reassigned)
            labels = self.split_all(merged, policies, kept)
            settled = adjusted_rand_score(reassigned, labels) == 1.0  # no merge, no split
            self.log.append({"round": round_, "k_in": k_in, "k_out": int(labels.max() + 1),
                             "settled": bool(settled)})
            if settled:  # another round would repeat the same tests on the same clusters
                return labels
        return self.reassign(self.absorb(labels))[0]

    # ------------------------------------------------------------------ the steps
    def absorb(self, labels: np.ndarray) -> np.ndarray:
        """Unassign (-1) the trajectories of clusters under ``min_cluster``; the rest
        renumbered. At least one cluster always stays: the largest."""
        sizes = np.bincount(labels[labels >= 0])
        small = sizes < self.settings.min_cluster
        small[np.argmax(sizes)] = False
        if small.any():
            self.log.append({"step": "absorb", "sizes": sizes[small].tolist()})
        kept = np.where(small[np.maximum(labels, 0)] | (labels < 0), -1, labels)
        return _compact(kept)

    def reassign(self, labels: np.ndarray, allowed: np.ndarray | None = None,
                 start: tuple[ClusterPolicies, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, ClusterPolicies]:
        """Policy-Guided K-means from ``labels`` (-1: unassigned, placed by the first fit):
        the labels at its fixed point and the policies. ``allowed`` ([E, K] bool) limits
        where each trajectory may go; ``start`` = (policies, member of each) warm-starts."""
        k = int(labels.max()) + 1 if allowed is None else allowed.shape[1]
        policies = self._policies(k)
        if start is not None:
            policies.start_from(*start)
        for _ in range(self.settings.pg_rounds):
            policies.fit(labels, self.settings.steps, self.settings.batch_size, self.generator)
            fit = policies.trajectory_fit(allowed)
            moved = np.argmax(fit, axis=1)
            if np.array_equal(moved, labels):
                break
            labels = moved
        if allowed is not None:
            return labels, policies
        # clusters the reassignment emptied are gone; renumber labels and policies alike
        kept = np.unique(labels)
        slim = self._policies(kept.size)
        slim.start_from(policies, kept)
        return _compact(labels), slim

    def split_all(self, labels: np.ndarray, policies: ClusterPolicies, kept: np.ndarray
                  ) -> np.ndarray:
        """Labels after every split that stands: the TAAT 2-means cut first, and, with
        ``mixture_second_cut``, a diagonal Gaussian mixture's cut of each cluster whose first
        cut was refused. The two cut differently: the 2-means along the direction of largest
        spread, which on TriFinger crosses two pinches whose resting fingers differ in a few
        features only; the mixture by the features' variances, which separates those pinches,
        while on Ant's imbalanced data it isolated the falling episodes where the 2-means had
        found the weak twins (docs/refinement.md)."""
        units, parent = self.propose_splits(labels, policies, kept)
        first, refused = self.split(units, parent)
        if not (self.settings.mixture_second_cut and refused.size):
            return first
        units, parent = self.propose_splits(labels, policies, kept, self._two_way_mixture,
                                            among=refused)
        second, _ = self.split(units, parent, cut="mixture")
        # a cluster is cut by at most one of the two: the pair of labels names every part
        return _compact(first * (int(second.max()) + 1) + second)

    def propose_splits(self, labels: np.ndarray, policies: ClusterPolicies, kept: np.ndarray,
                       cut: Callable[[np.ndarray], np.ndarray] | None = None,
                       among: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(unit of every trajectory, the cluster each unit came from): clusters big enough
        (or the clusters ``among``, whatever an earlier round said of them) are cut in two by
        ``cut`` (default: the TAAT 2-means) then a Policy-Guided 2-means inside them, both
        halves starting from the cluster's policy (``policies[kept[c]]`` for cluster c)."""
        cut = self._two_way_taat if cut is None else cut
        k = int(labels.max()) + 1
        sizes = np.bincount(labels, minlength=k)
        units = 2 * labels
        for c in np.flatnonzero(sizes >= 2 * self.settings.split_min) if among is None else among:
            members = np.flatnonzero(labels == c)
            if among is not None or not self._judged_whole(members):
                units[members] += cut(members)
        if np.array_equal(units, 2 * labels):  # nothing to propose: no reassignment to pay
            return labels.copy(), np.arange(k)
        present = np.bincount(units, minlength=2 * k) > 0
        allowed = (np.arange(2 * k) // 2 == labels[:, None]) & present
        units, _ = self.reassign(units, allowed, (policies, kept[np.arange(2 * k) // 2]))
        unit_sizes = np.bincount(units, minlength=2 * k)
        lone = unit_sizes < self.settings.split_min  # a half too small: withdraw the split
        units = np.where(lone[units] | lone[units ^ 1], 2 * labels, units)
        units = _compact(units)
        return units, _unit_parents(units, labels)

    def merge(self, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(labels after merging the clusters that do not differ, and for each new cluster
        the old one whose policy it keeps: its largest part). Average linkage of the
        clusters by held-out divergence over each pair's line (:func:`pair_lines`), cut at
        1. Sets ``self.nearest``: each new cluster's divergence to its nearest other, the
        scale its split is judged against."""
        k = int(labels.max()) + 1
        if k == 1:
            self.nearest = np.full(1, np.inf)
            self.floor = self.settings.merge_divergence
            return labels, np.zeros(1, dtype=np.int64)
        # a cluster under split_min / 2 trajectories learns too poor a policy to judge a merge
        # by (the toy's 8-trajectory behaviours: divergence -0.56 to -0.81 against every
        # cluster, i.e. "the same"): it never merges by the divergence, nor sets another
        # pair's scale; the larger clusters' policies judge it (:meth:`_judge_small`)
        sizes = np.bincount(labels, minlength=k)
        small = sizes < self.settings.judge_min
        measured, fit, test = self.held_out_divergence(labels, k, read_whole=small[labels])
        divergence = np.maximum(measured, 0)
        self.floor = line_floor(divergence, small, self.settings)
        lines = pair_lines(divergence, small, self.settings, self.floor)
        judged = np.where(small[:, None] | small[None, :], _NEVER, divergence / lines)
        np.fill_diagonal(judged, 0.0)
        tree = linkage(squareform(judged, checks=False), "average")
        joined = fcluster(tree, t=1.0, criterion="distance") - 1
        labels, dissolved, verdicts = self._judge_small(labels, small, fit, test)
        joined = _compact(np.where(np.isin(np.arange(k), dissolved), -1, joined))
        kept = np.array([np.flatnonzero(joined == c)[np.argmax(sizes[joined == c])]
                         for c in range(joined.max() + 1)])
        self.nearest = np.array([
            np.min(divergence[np.ix_((joined == c) & ~small, (joined != c) & ~small)],
                   initial=np.inf) for c in range(joined.max() + 1)])
        self.log.append({"step": "merge", "sizes": sizes.tolist(),
                         "divergence": np.round(measured, 4).tolist(),
                         "lines": np.round(lines, 4).tolist(), "floor": round(self.floor, 4),
                         "merged_into": joined.tolist(), "small": verdicts})
        return joined[labels], kept

    def _judge_small(self, labels: np.ndarray, small: np.ndarray, fit: np.ndarray,
                     test: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """(labels with the small clusters that the larger ones explain dissolved into them,
        and with fragments of one behaviour joined (:meth:`_join_small_pairs`), the clusters
        dissolved or joined into another, the verdict on each small one). ``fit`` [E, K]:
        every trajectory's held-out fit under every cluster's policy (NaN: not read);
        ``test``: the held-out trajectories.

        Two ways to be explained (the module docstring). The share alone keeps a fragment of a
        behaviour whose own trajectories fit it unevenly: TriFinger's expert, whose failed
        pushes fit its policy far worse than its clean ones, was cut into fragments that
        no cluster explained, though each sat 2-13x nearer the expert than the weak
        policy (docs/refinement.md)."""
        large = np.flatnonzero(~small)
        if not small.any() or large.size == 0:
            return labels, np.zeros(0, dtype=np.int64), []
        held_out = [test & (labels == c) for c in large]
        own = np.array([np.quantile(fit[rows, c], _EXPLAINED) if rows.any() else np.inf
                        for rows, c in zip(held_out, large, strict=True)])
        deficit = _deficits(labels, small, fit, test)
        labels = labels.copy()
        dissolved, decisions = [], []
        for c in np.flatnonzero(small):
            members = np.flatnonzero(labels == c)
            fits = fit[np.ix_(members, large)]
            share = float(np.mean(np.nanmax(fits - own, axis=1) >= 0))  # >= 0: explained
            to_large = np.sort(deficit[c, large])  # NaN (no held-out) last
            nearest = bool(large.size >= 2 and np.isfinite(to_large[1]) and to_large[1] > 0
                           and to_large[0] < self.settings.relative_divergence * to_large[1])
            gone = share >= 0.5 or nearest
            decisions.append({"cluster": int(c), "size": int(members.size),
                              "explained": round(share, 3),
                              "deficits": np.round(to_large[:2], 4).tolist(), "dissolved": gone})
            if gone:
                labels[members] = large[np.argmax(fits, axis=1)]
                dissolved.append(c)
        if self.settings.small_pairs:
            standing = np.setdiff1d(np.flatnonzero(small), dissolved)
            joined = self._join_small_pairs(labels, standing, large, deficit)
            dissolved.extend(joined)
            if joined:
                decisions.append({"joined": joined})
        return labels, np.array(sorted(dissolved), dtype=np.int64), decisions

    def _join_small_pairs(self, labels: np.ndarray, standing: np.ndarray, large: np.ndarray,
                          deficit: np.ndarray) -> list[int]:
        """Join (in ``labels``, in place) the small clusters that no larger one explains but
        that are fragments of one behaviour; return the clusters joined into another. Two
        such clusters are one behaviour where each one's deficit under the other's policy is
        under ``relative_divergence`` of its deficit under the nearest larger cluster: the
        scale of "another behaviour" is the one the larger clusters measure, not one the
        fragments set between themselves (pooling them blind, and so judging the pool
        against the fallback line, joined true behaviours: docs/refinement.md). One behaviour
        in three shards is a chain of such pairs, so the joins are the components of the
        mutual pairs, each into its largest fragment."""
        if standing.size < 2:
            return []
        to_large = deficit[np.ix_(standing, large)]
        scale = np.min(np.where(np.isnan(to_large), np.inf, to_large), axis=1)
        measured = np.isfinite(scale) & (scale > 0)  # inf: no larger cluster held out
        pair = deficit[np.ix_(standing, standing)]  # NaN (never close) on the diagonal
        close = (pair < self.settings.relative_divergence * scale[:, None]) & measured[:, None]
        _, component = connected_components(close & close.T, directed=False)
        joined = []
        for part in np.unique(component):
            members = standing[component == part]
            if members.size > 1:
                into = members[np.argmax([(labels == c).sum() for c in members])]
                for c in members[members != into]:
                    labels[labels == c] = into
                    joined.append(int(c))
        return joined

    def split(self, units: np.ndarray, parent: np.ndarray, cut: str = "2-means"
              ) -> tuple[np.ndarray, np.ndarray]:
        """(clusters after the proposed splits whose halves differ (held-out) by at least the
        parent's line (:func:`two_behaviour_line`, from its nearest other cluster), the
        others rejoined; the parents whose split was refused). ``cut`` names the proposal's
        first cut in the log."""
        n_units = int(units.max()) + 1
        if n_units == parent.max() + 1:  # nothing proposed
            return parent[units], np.zeros(0, dtype=np.int64)
        divergence = self.held_out_divergence(units, n_units, siblings_only=parent)[0]
        cluster = parent.copy()
        next_cluster = int(parent.max()) + 1
        decisions, refused = [], []
        for p in np.unique(parent):
            halves = np.flatnonzero(parent == p)
            if halves.size == 2:
                gap = float(divergence[halves[0], halves[1]])
                line = two_behaviour_line(self.nearest[p], self.settings, self.floor)
                keep = gap >= line
                decisions.append({"cluster": int(p), "divergence": round(gap, 4),
                                  "line": round(line, 4),
                                  "sizes": [int((units == h).sum()) for h in halves],
                                  "split": bool(keep)})
                if keep:
                    cluster[halves[1]] = next_cluster
                    next_cluster += 1
                else:
                    self.kept_whole.append(np.flatnonzero(parent[units] == p))
                    refused.append(int(p))
        self.log.append({"step": "split", "cut": cut, "decisions": decisions})
        return _compact(cluster[units]), np.array(refused, dtype=np.int64)

    # ------------------------------------------------------------------ the evidence
    def held_out_divergence(self, units: np.ndarray, n_units: int,
                            siblings_only: np.ndarray | None = None,
                            read_whole: np.ndarray | None = None
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """([U, U] symmetric divergence, 0 on the diagonal, see the module docstring;
        [E, U] each trajectory's mean log-density per action dimension under each held-out
        policy, NaN where not read; [E] bool, the held-out trajectories). With
        ``siblings_only`` (the parent of each unit) only units of one parent are compared
        (a split's two halves), and the other pairs are +inf. ``read_whole`` ([E] bool):
        trajectories also read, both halves, by every policy."""
        test = self.rng.random(units.size) < 0.5
        learners = np.where(test, -1, units)
        policies = self._policies(n_units)
        policies.fit(learners, self.settings.test_steps, self.settings.batch_size,
                     self.generator)
        support = None
        if self.settings.support_weighted:
            support = StateSupport(n_units, self.sample, self.settings.hidden, self.generator,
                                   self.settings.learning_rate)
            support.fit(learners, self.settings.test_steps, self.settings.batch_size,
                        self.generator)
        read = np.broadcast_to(test[:, None], (units.size, n_units))
        if siblings_only is not None:
            read = read & (siblings_only[None, :] == siblings_only[units][:, None])
        if read_whole is not None:
            read = read | read_whole[:, None]
        per_row = policies.row_log_density(read) / self.sample.actions.shape[1]
        owner = self.sample.owner
        gap = np.zeros((n_units, n_units))
        for unit in range(n_units):
            rows = np.flatnonzero(test[owner] & (units[owner] == unit))
            if rows.size:
                better = per_row[rows, unit][:, None] - per_row[rows]  # NaN: not read
                weight = (None if support is None else
                          overlap_weight(support.log_odds(rows), np.full(rows.size, unit)))
                gap[unit] = _supported_gap(better, weight, owner[rows])
        divergence = np.minimum(gap, gap.T)
        np.fill_diagonal(divergence, 0.0)
        return divergence, self.sample.trajectory_means(per_row), test

    def _judged_whole(self, members: np.ndarray) -> bool:
        """Whether a round rejected the split of a cluster with mostly these members."""
        for whole in self.kept_whole:
            shared = np.intersect1d(members, whole, assume_unique=True).size
            if shared >= _KEPT_WHOLE_OVERLAP * (members.size + whole.size - shared):
                return True
        return False

    def _policies(self, n_members: int) -> ClusterPolicies:
        return ClusterPolicies(n_members, self.sample, self.settings.hidden, self.generator,
                               self.settings.learning_rate, fused_adam=True,
                               shared_trunk=self.settings.shared_trunk)

    def _two_way_taat(self, members: np.ndarray) -> np.ndarray:
        """0/1: a two-way k-means of the members' TAATs."""
        return single_thread_kmeans(self.taat[members], 2, 4, int(self.rng.integers(2**31 - 1)))

    def _two_way_mixture(self, members: np.ndarray) -> np.ndarray:
        """0/1: a two-component diagonal Gaussian mixture of the members' TAATs, with
        gmm-bic-taat's variance floor."""
        features = self.taat[members]
        model = floored_mixture(features, 2, VARIANCE_FLOOR,
                                random_state=int(self.rng.integers(2**31 - 1)))
        return model.predict(features).astype(np.int64)


def two_behaviour_line(scale: float, settings: RefineSettings, floor: float) -> float:
    """The held-out divergence from which two clusters count as two behaviours, given the
    divergence to the nearest other behaviour (``scale``): ``relative_divergence`` of it, never
    under ``floor`` (:func:`line_floor`); with nothing to compare against (inf),
    ``split_divergence``."""
    if not np.isfinite(scale):
        return settings.split_divergence
    return max(floor, settings.relative_divergence * scale)


def line_floor(divergence: np.ndarray, small: np.ndarray, settings: RefineSettings) -> float:
    """The floor of a round's lines: ``relative_divergence`` of the median divergence between
    two clusters (clusters marked ``small`` left out), within [``merge_divergence_min``,
    ``merge_divergence``]. Where every behaviour is close to the others (the noisy toy's are
    0.022-0.050 from their nearest) the floor comes down with them; where most clusters are far
    apart it stays at ``merge_divergence``, so that fragments of one behaviour, which measure
    a few hundredths apart, still join when the nearest third cluster is another fragment."""
    large = np.flatnonzero(~small)
    pairs = divergence[np.ix_(large, large)][np.triu_indices(large.size, 1)]
    if pairs.size == 0:
        return settings.merge_divergence
    scaled = settings.relative_divergence * float(np.median(pairs))
    return max(settings.merge_divergence_min, min(settings.merge_divergence, scaled))


def pair_lines(divergence: np.ndarray, small: np.ndarray, settings: RefineSettings,
               floor: float) -> np.ndarray:
    """[K, K] the line of every pair of clusters: its scale is the divergence of either one to
    its nearest third cluster; clusters marked ``small`` set no scale. A pair with no third to
    compare against merges only under ``floor``."""
    k = divergence.shape[0]
    lines = np.full((k, k), floor)
    to_third = np.where(small[None, :], np.inf, divergence)
    for i, j in zip(*np.triu_indices(k, 1), strict=True):  # K is a handful of clusters
        third = np.ones(k, dtype=bool)
        third[[i, j]] = False
        scale = np.min(np.minimum(to_third[i], to_third[j])[third], initial=np.inf)
        if np.isfinite(scale):
            lines[i, j] = lines[j, i] = two_behaviour_line(scale, settings, floor)
    return lines


def _deficits(labels: np.ndarray, small: np.ndarray, fit: np.ndarray, test: np.ndarray
              ) -> np.ndarray:
    """[K, K] a small cluster's *deficit* under every cluster's policy: that cluster's own
    held-out median fit minus the small cluster's median fit there (rows of the small clusters
    only, NaN elsewhere and under a cluster with no held-out trajectory)."""
    k = small.size
    held_out = test[None, :] & (labels[None, :] == np.arange(k)[:, None])  # [K, E]
    centre = np.array([np.median(fit[rows, j]) if rows.any() else np.nan
                       for j, rows in enumerate(held_out)])
    out = np.full((k, k), np.nan)
    for c in np.flatnonzero(small):  # small clusters are read whole by every policy
        out[c] = centre - np.median(fit[labels == c], axis=0)
        out[c, c] = np.nan
    return out


def _supported_gap(better: np.ndarray, weight: np.ndarray | None, owner: np.ndarray
                   ) -> np.ndarray:
    """[U] how much better a unit's policy explains its held-out trajectories than every
    other unit's: per trajectory the overlap-weighted mean of ``better`` ([R, U], its rows'
    log-density advantage, NaN where not read: +inf), then the median over the trajectories
    weighted by their overlap. Only trajectories with at least ``_COVERED`` steps' worth of
    overlap count; with fewer than ``_FEW_COVERED`` of them, the plain median of the
    unweighted means (two clusters that share no states are judged as before), which is
    also the whole test without a ``weight``."""
    starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    lengths = np.diff(np.r_[starts, owner.size])[:, None]
    plain = np.add.reduceat(better, starts, axis=0) / lengths
    out = np.median(plain, axis=0)
    if weight is not None:
        cover = np.add.reduceat(weight, starts, axis=0)
        weighted = np.add.reduceat(weight * better, starts, axis=0) / cover
        for other in range(better.shape[1]):  # a handful of clusters
            covered = cover[:, other] >= _COVERED
            if covered.sum() >= _FEW_COVERED and np.isfinite(out[other]):
                out[other] = _weighted_median(weighted[covered, other], cover[covered, other])
    return np.where(np.isnan(out), np.inf, out)


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    """The value where the weights sorted by value reach half their total."""
    order = np.argsort(values)
    cumulative = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cumulative, cumulative[-1] / 2)])


def _unit_parents(units: np.ndarray, parent: np.ndarray) -> np.ndarray:
    """[U] the parent cluster of each unit (units never straddle parents)."""
    out = np.zeros(int(units.max()) + 1, dtype=np.int64)
    out[units] = parent
    return out


def _compact(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered 0..K-1 in order of their values; -1 (unassigned) stays -1."""
    out = np.full(labels.shape, -1, dtype=np.int64)
    assigned = labels >= 0
    out[assigned] = np.unique(labels[assigned], return_inverse=True)[1]
    return out
