"""The transitions of a set of episodes as torch tensors, and seeded minibatches of them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError


@dataclass(frozen=True)
class Transitions:
    """Flat float32 tensors of (s, a, r, s', terminal) for offline RL."""

    observations: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_observations: torch.Tensor
    terminals: torch.Tensor  # 1.0 where the MDP ended (terminations, not truncations)

    @classmethod
    def of_episodes(cls, data: Trajectories, episodes: np.ndarray | None = None) -> Transitions:
        """The steps of ``episodes`` (all when None), in dataset order."""
        rows = (np.arange(data.n_transitions) if episodes is None
                else data.rows_of_episodes(np.asarray(episodes)))
        return cls.of_rows(data, rows)

    @classmethod
    def of_rows(cls, data: Trajectories, rows: np.ndarray) -> Transitions:
        """The given steps (a per-transition cluster need not be whole episodes)."""
        rows = np.asarray(rows)
        if rows.size == 0:
            raise MbbenchError("no transitions to learn from (empty set of episodes)")

        def tensor(array: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(np.ascontiguousarray(array[rows], dtype=np.float32))

        return cls(tensor(data.observations), tensor(data.actions), tensor(data.rewards),
                   tensor(data.next_observations), tensor(data.terminations))

    def __len__(self) -> int:
        return self.observations.shape[0]

    def sample(self, batch_size: int, generator: torch.Generator) -> Transitions:
        """A minibatch drawn uniformly with replacement (as d3rlpy's replay buffer does)."""
        index = torch.randint(len(self), (batch_size,), generator=generator)
        return Transitions(self.observations[index], self.actions[index], self.rewards[index],
                           self.next_observations[index], self.terminals[index])
