"""One Gaussian behaviour-cloning policy per cluster, all trained as one batched network.

Shared by pg-kmeans (:mod:`mbbench.baselines.pg_kmeans`) and the refinement of
behaviour-aware (:mod:`mbbench.methods.blocks.refinement`): both judge a trajectory by how
likely each cluster's policy makes its actions. States and actions are standardised over the
dataset; each policy is an MLP mean (:class:`~mbbench.methods.blocks.networks.EnsembleMLP`,
one member per cluster, or, for the refinement, :class:`~.networks.SharedTrunkMLP`: one trunk
and a linear head per cluster) with a state-independent log standard deviation per action
dimension. A trajectory's fit to a policy is the mean log-density of its (sampled) steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from mbbench.data import Trajectories
from mbbench.features import standardise
from mbbench.methods.blocks.networks import EnsembleMLP, SharedTrunkMLP

_LOG_2PI = math.log(2 * math.pi)


@dataclass(frozen=True)
class StepSample:
    """Up to ``per_trajectory`` random steps of every trajectory, grouped by trajectory, with
    states and actions standardised over the sample."""

    states: torch.Tensor  # [R, S] standardised
    actions: torch.Tensor  # [R, A] standardised
    owner: np.ndarray  # [R] trajectory of each row
    starts: np.ndarray  # [E + 1] offsets of each trajectory's rows

    @classmethod
    def of(cls, data: Trajectories, per_trajectory: int, rng: np.random.Generator
           ) -> StepSample:
        """``per_trajectory = 0`` keeps every step."""
        episode = data.episode_index
        if per_trajectory > 0:
            order = np.lexsort((rng.random(data.n_transitions), episode))
            rank = np.arange(data.n_transitions) - data.episode_starts[episode[order]]
            rows = np.sort(order[rank < per_trajectory])
        else:
            rows = np.arange(data.n_transitions)
        counts = np.bincount(episode[rows], minlength=data.n_episodes)
        return cls(torch.from_numpy(standardise(data.observations[rows]).astype(np.float32)),
                   torch.from_numpy(standardise(data.actions[rows]).astype(np.float32)),
                   episode[rows], np.concatenate([[0], np.cumsum(counts)]))

    def trajectory_means(self, per_row: np.ndarray) -> np.ndarray:
        """[E, M] mean over each trajectory's rows of the [R, M] values."""
        lengths = np.diff(self.starts)
        return np.add.reduceat(per_row, self.starts[:-1], axis=0) / lengths[:, None]


class ClusterPolicies:
    """``n_members`` Gaussian policies with MLP means and per-dimension log stds.

    ``fused_adam``: torch's fused Adam kernel instead of its per-parameter loop, 1.2x faster
    on these small shapes (perf/bench_refinement_fit.py) but not bit-identical, so each method
    keeps the optimiser its published rows were made with (the refinement fused,
    pg-kmeans not)."""

    def __init__(self, n_members: int, sample: StepSample, hidden: int,
                 generator: torch.Generator, learning_rate: float, fused_adam: bool = False,
                 shared_trunk: bool = False):
        self.sample = sample
        network = SharedTrunkMLP if shared_trunk else EnsembleMLP
        self.mean = network(n_members, sample.states.shape[1], hidden, 2, generator,
                                out_dim=sample.actions.shape[1])
        self.log_std = torch.nn.Parameter(torch.zeros(n_members, 1, sample.actions.shape[1]))
        self.optimiser = torch.optim.Adam([*self.mean.parameters(), self.log_std],
                                          lr=learning_rate, fused=fused_adam)

    @property
    def n_members(self) -> int:
        return self.log_std.shape[0]

    @torch.no_grad()
    def start_from(self, source: ClusterPolicies, members: np.ndarray) -> None:
        """Member m starts as ``source``'s member ``members[m]`` (a split's two halves begin
        as their cluster's policy); the optimiser starts afresh."""
        index = torch.from_numpy(np.asarray(members, dtype=np.int64))
        for mine, theirs in zip(self.mean.parameters(), source.mean.parameters(), strict=True):
            # a shared trunk's parameters (one member) are taken whole
            mine.copy_(theirs[index] if mine.shape[0] == index.numel() else theirs)
        self.log_std.copy_(source.log_std[index])

    def _log_prob(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """[M, B] log-density of ``actions`` ([M, B, A] or [B, A]) given ``states``."""
        return _gaussian_log_density(actions, self.mean(states), self.log_std)

    def fit(self, member_of_trajectory: np.ndarray, steps: int, batch_size: int,
            generator: torch.Generator) -> None:
        """``steps`` Adam steps; member m learns from the rows of the trajectories assigned to
        it (-1: none). Every step draws ``batch_size`` rows per member."""
        self.fit_draws(MemberRows.of(member_of_trajectory[self.sample.owner], self.n_members),
                       steps, batch_size, generator)

    def fit_draws(self, draws: MemberRows, steps: int, batch_size: int,
                  generator: torch.Generator) -> None:
        """:meth:`fit` from given draws, whose members' rows may overlap
        (:meth:`MemberRows.of_sets`: a policy learned from two clusters together)."""
        for _ in range(steps):
            rows = draws.draw(batch_size, generator)
            log_prob = self._log_prob(self.sample.states[rows], self.sample.actions[rows])
            loss = -(log_prob.mean(1) * draws.present).sum()  # a member with no data idles
            self.optimiser.zero_grad(set_to_none=True)
            loss.backward()
            self.optimiser.step()

    @torch.no_grad()
    def row_log_density(self, allowed: np.ndarray | None = None, chunk: int = 32_768
                        ) -> np.ndarray:
        """[R, M] log-density of every sampled row's action under every policy; with
        ``allowed`` ([E, M] bool) only for the rows of allowed trajectories (NaN elsewhere),
        member by member, so a split proposal or a held-out test pays for the scores it
        reads, not for all."""
        states, actions = self.sample.states, self.sample.actions
        if allowed is None:
            parts = [self._log_prob(states[i:i + chunk], actions[i:i + chunk]).T
                     for i in range(0, states.shape[0], chunk)]
            return torch.cat(parts).numpy().astype(np.float64)
        out = np.full((states.shape[0], self.n_members), np.nan)
        row_allowed = allowed[self.sample.owner]
        for m in np.flatnonzero(allowed.any(axis=0)):
            rows = np.flatnonzero(row_allowed[:, m])
            index = torch.from_numpy(rows)
            out[rows, m] = _gaussian_log_density(
                actions[index], self.mean.member(m, states[index]), self.log_std[m]).numpy()
        return out

    def trajectory_fit(self, allowed: np.ndarray | None = None) -> np.ndarray:
        """[E, M] mean log-density of every trajectory's sampled actions under every policy;
        with ``allowed`` ([E, M] bool) only where allowed (-inf elsewhere)."""
        if allowed is None:
            return self.sample.trajectory_means(self.row_log_density())
        per_row = np.nan_to_num(self.row_log_density(allowed), nan=0.0)
        return np.where(allowed, self.sample.trajectory_means(per_row), -np.inf)


@dataclass(frozen=True)
class MemberRows:
    """Balanced draws: the same number of rows for every member, each from its own rows.
    Shared by the cluster policies and the state-support classifier, which learn from the
    same assignment of rows to members."""

    order: torch.Tensor  # the assigned rows, grouped by member
    counts: torch.Tensor  # [M] rows of each member
    offsets: torch.Tensor  # [M] where each member's rows start in ``order``

    @classmethod
    def of(cls, member_of_row: np.ndarray, n_members: int) -> MemberRows:
        """``member_of_row`` -1: a row no member learns from."""
        kept = np.flatnonzero(member_of_row >= 0)
        order = torch.from_numpy(kept[np.argsort(member_of_row[kept], kind="stable")])
        counts = torch.from_numpy(np.bincount(member_of_row[kept], minlength=n_members))
        return cls(order, counts, torch.cumsum(counts, 0) - counts)

    @classmethod
    def of_sets(cls, row_sets: list[np.ndarray]) -> MemberRows:
        """Member m draws from ``row_sets[m]``; a row may belong to several members."""
        counts = np.array([rows.size for rows in row_sets], dtype=np.int64)
        return cls(torch.from_numpy(np.concatenate(row_sets).astype(np.int64)),
                   torch.from_numpy(counts), torch.from_numpy(np.cumsum(counts) - counts))

    @property
    def present(self) -> torch.Tensor:
        """[M] bool: the members with rows to learn from."""
        return self.counts > 0

    def draw(self, batch_size: int, generator: torch.Generator) -> torch.Tensor:
        """[M, batch_size] row indices, uniform within each member's rows (a member with none
        gets arbitrary rows; mask it with :attr:`present`)."""
        draw = (torch.rand(self.counts.numel(), batch_size, generator=generator)
                * self.counts[:, None]).long()
        return self.order[(self.offsets[:, None] + draw).clamp(max=max(len(self.order) - 1, 0))]


def _gaussian_log_density(actions: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor
                          ) -> torch.Tensor:
    """Log-density of ``actions`` under N(mean, exp(log_std)^2) per dimension, summed over
    the last (action) axis."""
    z = (actions - mean) / log_std.exp()
    return -0.5 * (z**2 + 2 * log_std + _LOG_2PI).sum(-1)


def repair_empty(labels: np.ndarray, fit: np.ndarray, k: int) -> np.ndarray:
    """Give each empty cluster the trajectory worst explained by its own cluster (the usual
    k-means repair), so ``k`` clusters come back."""
    labels = labels.copy()
    for empty in np.setdiff1d(np.arange(k), labels):
        own = fit[np.arange(len(labels)), labels]
        sizes = np.bincount(labels, minlength=k)
        movable = sizes[labels] > 1
        if not movable.any():
            break
        worst = np.flatnonzero(movable)[np.argmin(own[movable])]
        labels[worst] = empty
    return labels
