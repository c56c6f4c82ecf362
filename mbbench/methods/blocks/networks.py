"""The batched ensemble network that the paper's PU filter, pg-kmeans and the refinement share.

Members are stacked along a leading axis and run with ``torch.baddbmm``: on a CPU, training M
small networks this way costs little more than training one.
"""

from __future__ import annotations

import math

import torch


class EnsembleMLP(torch.nn.Module):
    """``n_members`` MLPs with identical shapes, evaluated in one batched pass: the PU filter's
    bagged classifiers and the per-cluster policies of pg-kmeans and the refinement."""

    def __init__(self, n_members: int, in_dim: int, hidden: int, layers: int,
                 generator: torch.Generator, out_dim: int = 1):
        super().__init__()
        self.out_dim = out_dim
        dims = [in_dim] + [hidden] * layers + [out_dim]
        self.weights = torch.nn.ParameterList()
        self.biases = torch.nn.ParameterList()
        for fan_in, fan_out in zip(dims[:-1], dims[1:], strict=True):
            bound = 1.0 / math.sqrt(fan_in)  # torch.nn.Linear's default initialisation
            w = (torch.rand(n_members, fan_in, fan_out, generator=generator) * 2 - 1) * bound
            b = (torch.rand(n_members, 1, fan_out, generator=generator) * 2 - 1) * bound
            self.weights.append(torch.nn.Parameter(w))
            self.biases.append(torch.nn.Parameter(b))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """[M, B, in] (or [B, in], shared by all members) -> [M, B] (one output: logits) or
        [M, B, out_dim]."""
        if x.dim() == 2:
            x = x.unsqueeze(0).expand(self.weights[0].shape[0], -1, -1)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(b, x, w)
            if i < len(self.weights) - 1:
                x = torch.relu(x)
        return x.squeeze(-1) if self.out_dim == 1 else x

    def member(self, m: int, x: torch.Tensor) -> torch.Tensor:
        """[B, in] -> [B, out_dim]: member ``m`` alone (scoring rows that only one member
        needs costs one member's work, not ``n_members``')."""
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.addmm(b[m], x, w[m])
            if i < len(self.weights) - 1:
                x = torch.relu(x)
        return x


class SharedTrunkMLP(torch.nn.Module):
    """One MLP trunk shared by every member, then a linear head per member: the members
    differ only in how they read the trunk's features. A member that learns from few rows then
    generalises as well as one that learns from many, since its features come from all of
    them (the refinement's held-out test, docs/refinement.md). The interface is
    :class:`EnsembleMLP`'s."""

    def __init__(self, n_members: int, in_dim: int, hidden: int, layers: int,
                 generator: torch.Generator, out_dim: int = 1):
        super().__init__()
        self.out_dim = out_dim
        self.trunk = EnsembleMLP(1, in_dim, hidden, layers - 1, generator, out_dim=hidden)
        self.heads = EnsembleMLP(n_members, hidden, hidden, 0, generator, out_dim=out_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """[M, B, in] (or [B, in]) -> [M, B, out_dim] (or [M, B] for one output)."""
        members = self.heads.weights[0].shape[0]
        if x.dim() == 2:  # one input for every member: the trunk runs once, not M times
            return self.heads(torch.relu(self.trunk(x.unsqueeze(0))).expand(members, -1, -1))
        features = torch.relu(self.trunk(x.reshape(1, -1, x.shape[-1]))).reshape(
            members, x.shape[1], -1)
        return self.heads(features)

    def member(self, m: int, x: torch.Tensor) -> torch.Tensor:
        """[B, in] -> [B, out_dim]: member ``m`` alone."""
        return self.heads.member(m, torch.relu(self.trunk.member(0, x)))
