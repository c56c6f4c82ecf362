"""Where two clusters' states overlap: a state classifier whose odds are a density ratio.

The refinement judges two clusters by how much better each one's policy explains its own
actions than the other's (:mod:`mbbench.methods.blocks.refinement`). That comparison is
only fair on states both policies learned from: one behaviour seen in two regions of the state
space (Ant's episodes that fall early and those that do not) would otherwise count as two,
because each half's policy extrapolates wildly on the other half's states.

A softmax classifier over the clusters, trained on balanced draws (every cluster equally often),
estimates p(j | s) / p(i | s) = density_j(s) / density_i(s), the usual density-ratio trick.
The *overlap weight* of a state for the pair (i, j) is min(r, 1 / r) of that ratio: 1 where
both clusters are as likely, near 0 where one of them never goes.
"""

from __future__ import annotations

import numpy as np
import torch

from mbbench.methods.blocks.cluster_policies import MemberRows, StepSample
from mbbench.methods.blocks.networks import EnsembleMLP


class StateSupport:
    """A softmax classifier from a sampled state to the cluster it belongs to."""

    def __init__(self, n_clusters: int, sample: StepSample, hidden: int,
                 generator: torch.Generator, learning_rate: float):
        self.sample = sample
        self.n_clusters = n_clusters
        self.logits = EnsembleMLP(1, sample.states.shape[1], hidden, 2, generator,
                                  out_dim=n_clusters)
        # fused: as the refinement's cluster policies (ClusterPolicies' docstring)
        self.optimiser = torch.optim.Adam(self.logits.parameters(), lr=learning_rate,
                                          fused=True)

    def fit(self, cluster_of_trajectory: np.ndarray, steps: int, batch_size: int,
            generator: torch.Generator) -> None:
        """``steps`` Adam steps of cross-entropy on ``batch_size`` rows of every cluster per
        step (-1: a trajectory it does not learn from)."""
        draws = MemberRows.of(cluster_of_trajectory[self.sample.owner], self.n_clusters)
        target = torch.arange(self.n_clusters).repeat_interleave(batch_size)
        weight = draws.present.float().repeat_interleave(batch_size)
        for _ in range(steps):
            rows = draws.draw(batch_size, generator).reshape(-1)
            logits = self.logits(self.sample.states[rows])[0]
            loss = torch.nn.functional.cross_entropy(logits, target, reduction="none")
            loss = (loss * weight).sum() / weight.sum()  # a cluster with no rows is never drawn
            self.optimiser.zero_grad(set_to_none=True)
            loss.backward()
            self.optimiser.step()

    @torch.no_grad()
    def log_odds(self, rows: np.ndarray) -> np.ndarray:
        """[len(rows), K] log p(cluster | state) of the given sampled rows (balanced priors)."""
        logits = self.logits(self.sample.states[torch.from_numpy(rows)])[0]
        return torch.log_softmax(logits, dim=-1).numpy().astype(np.float64)


def overlap_weight(log_odds: np.ndarray, own: np.ndarray) -> np.ndarray:
    """[R, K] min(r, 1 / r) of the density ratio between every cluster and row r's ``own``
    cluster at row r's state (1 for the own cluster itself)."""
    own_log_odds = np.take_along_axis(log_odds, own[:, None], axis=1)
    return np.exp(-np.abs(log_odds - own_log_odds))
