"""The synthetic ``toy`` task: a damped point mass on springs, driven by parametric policies.

It exists so that every part of mbbench can be tested on real, labelled :class:`Trajectories`
in milliseconds, with a separation between behaviours that the caller controls.

Environment (``d`` = ``act_dim``): state ``s = [p, v]`` with position and velocity in R^d;
``v' = 0.8 v + 0.2 (a - k p)``, ``p' = p + 0.1 v'``; reward ``-|p|``. An episode is truncated at
its horizon (drawn per episode) or terminated when ``|p|`` leaves the arena.

Behaviour ``k``: ``a = clip(bias_k - gain_k * p - 0.5 v + noise, -1, 1)`` with Gaussian noise of
std ``sigma_k``. The biases sit on a lattice whose nearest neighbours are ``separation`` apart,
so single actions overlap heavily (per-step noise ``sigma`` >> ``separation``) while
trajectory-averaged actions (TAAT) separate: the situation the paper describes. With
``pair_closeness < 1`` behaviours ``2j`` and ``2j+1`` are pulled together like the paper's
same-tier policy pairs; ``quality_spread`` makes later tiers noisier ("uneven data quality").
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass

import numpy as np

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.generate.variants import IMBALANCED_SHARES, build_variant

TOY_ENV_ID = "mbbench/PointMass-v0"
SPRING = 1.0
ARENA = 6.0


@dataclass(frozen=True)
class ToyConfig:
    """Every number that decides a toy dataset."""

    n_behaviours: int = 6  # number of behaviour policies (= true K)
    episodes_per_behaviour: int = 40  # episodes of each behaviour in the mixed variant
    act_dim: int = 3  # action dimension d; observations have 2d dimensions
    separation: float = 0.25  # distance between neighbouring behaviour biases
    sigma: float = 0.3  # per-step Gaussian action noise of the first tier
    quality_spread: float = 0.25  # tier t's noise is sigma * (1 + quality_spread * t)
    pair_closeness: float = 1.0  # 1: lattice spacing; <1 pulls behaviour pairs (2j, 2j+1) together
    min_length: int = 60  # shortest episode horizon
    max_length: int = 140  # longest episode horizon
    seed: int = 0  # seed of the one numpy Generator every draw comes from
    layout: str = "lattice"  # "lattice": biases around the origin, the clustering benchmark;
    #                          "tiered": tier t's pair sits t * separation along one axis with
    #                          gains falling by tier, so the experts hold the mass at the
    #                          origin best and averaging the behaviours (what BC on the mix
    #                          learns) is worse than the experts: the downstream toy


def point_mass_step(pos: np.ndarray, vel: np.ndarray, action: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """One step of the toy's dynamics (vectorised over any leading axes); shared by the dataset
    rollout below and the online environment :mod:`mbbench.generate.point_mass`."""
    vel = 0.8 * vel + 0.2 * (action - SPRING * pos)
    return pos + 0.1 * vel, vel


def behaviour_biases(config: ToyConfig) -> np.ndarray:
    """[K, d] biases: the K lattice points nearest the origin, spaced ``separation`` apart, or
    for ``layout="tiered"`` the pairs of each tier ``tier * separation`` along the first axis
    (partners ``separation * pair_closeness / 2`` apart along the second)."""
    k, d = config.n_behaviours, config.act_dim
    if config.layout == "tiered":
        tier = np.arange(k) // 2
        points = np.zeros((k, d))
        points[:, 0] = tier
        if d > 1:
            points[:, 1] = np.where(np.arange(k) % 2 == 0, -0.25, 0.25) * config.pair_closeness
        return config.separation * points
    span = int(np.ceil(k ** (1.0 / d))) + 1
    grid = np.array(list(itertools.product(range(-span, span + 1), repeat=d)), dtype=np.float64)
    order = np.lexsort((*grid.T[::-1], np.linalg.norm(grid, axis=1)))
    points = grid[order[:k]]
    if config.pair_closeness != 1.0:
        pairs = np.arange(1, k, 2)
        partner = points[pairs - 1]
        points[pairs] = partner + config.pair_closeness * (points[pairs] - partner)
    return config.separation * (points - points.mean(axis=0))


def make_toy_dataset(config: ToyConfig | None = None, variant: str = "mixed") -> Trajectories:
    """Roll out every behaviour and return the labelled dataset (episodes in random order).

    ``variant`` is ``mixed``, ``imbalanced`` (5:5:3:3:1:1, needs 6 behaviours) or ``noisy``.
    """
    config = config or ToyConfig()
    _check(config, variant)
    rng = np.random.default_rng(config.seed)
    biases = behaviour_biases(config)
    tiers = np.arange(config.n_behaviours) // 2
    sigmas = config.sigma * (1.0 + config.quality_spread * tiers)
    gains = 0.5 + 0.5 * np.arange(config.n_behaviours) / max(config.n_behaviours - 1, 1)
    if config.layout == "tiered":
        gains = 1.0 - 0.25 * tiers  # experts pull back to the origin hardest

    labels = np.repeat(np.arange(config.n_behaviours), config.episodes_per_behaviour)
    labels = labels[rng.permutation(labels.size)]
    mixed = _rollout(config, labels, biases[labels], gains[labels], sigmas[labels], rng)
    policies = [
        {
            "policy_id": f"toy-b{k}",
            "algorithm": "parametric",
            "seed": k,
            "tier": ("expert", "intermediate", "weak")[min(int(tiers[k]), 2)],
            "bias": biases[k].round(6).tolist(),
            "gain": float(gains[k]),
            "sigma": float(sigmas[k]),
            "mean_return": float(mixed.episode_returns[mixed.labels == k].mean()),
        }
        for k in range(config.n_behaviours)
    ]
    mixed = mixed.with_metadata(
        task="toy", env_id=TOY_ENV_ID, preset="default", variant="mixed",
        policies=policies, toy_config=asdict(config),
    )
    return build_variant(mixed, variant, rng)


def _rollout(
    config: ToyConfig,
    labels: np.ndarray,
    bias: np.ndarray,
    gain: np.ndarray,
    sigma: np.ndarray,
    rng: np.random.Generator,
) -> Trajectories:
    """Simulate all episodes in parallel: a loop over time steps, vectorised over episodes."""
    n_ep, d = labels.size, config.act_dim
    horizon = rng.integers(config.min_length, config.max_length + 1, size=n_ep)
    t_max = int(horizon.max())
    pos = rng.uniform(-1.0, 1.0, size=(n_ep, d))
    vel = np.zeros((n_ep, d))
    obs = np.zeros((t_max + 1, n_ep, 2 * d))
    act = np.zeros((t_max, n_ep, d))
    alive = np.ones(n_ep, dtype=bool)
    length = np.zeros(n_ep, dtype=np.int64)
    terminated = np.zeros(n_ep, dtype=bool)
    obs[0] = np.concatenate([pos, vel], axis=1)
    for t in range(t_max):
        noise = rng.standard_normal((n_ep, d)) * sigma[:, None]
        a = np.clip(bias - gain[:, None] * pos - 0.5 * vel + noise, -1.0, 1.0)
        pos, vel = point_mass_step(pos, vel, a)
        act[t] = a
        obs[t + 1] = np.concatenate([pos, vel], axis=1)
        length += alive
        out = alive & (np.abs(pos).max(axis=1) > ARENA)
        terminated |= out
        alive &= ~out & (t + 1 < horizon)
    step_mask = (np.arange(t_max)[:, None] < length[None, :]).T  # [E, T]
    obs_e = obs.transpose(1, 0, 2)
    observations = obs_e[:, :-1][step_mask]
    next_observations = obs_e[:, 1:][step_mask]
    actions = act.transpose(1, 0, 2)[step_mask]
    rewards = -np.linalg.norm(next_observations[:, :d], axis=1)
    starts = np.concatenate([[0], np.cumsum(length)])
    last = starts[1:] - 1
    terminations = np.zeros(starts[-1], dtype=bool)
    truncations = np.zeros(starts[-1], dtype=bool)
    terminations[last] = terminated
    truncations[last] = ~terminated
    return Trajectories.from_arrays(
        observations, actions, rewards, next_observations, terminations, truncations,
        starts, labels,
    )


def _check(config: ToyConfig, variant: str) -> None:
    if config.n_behaviours < 1 or config.episodes_per_behaviour < 1:
        raise MbbenchError("toy: n_behaviours and episodes_per_behaviour must be >= 1")
    if not 1 <= config.min_length <= config.max_length:
        raise MbbenchError("toy: need 1 <= min_length <= max_length")
    if config.layout not in ("lattice", "tiered"):
        raise MbbenchError(f"toy: layout must be lattice or tiered, got {config.layout!r}")
    if variant == "imbalanced" and config.n_behaviours != len(IMBALANCED_SHARES):
        raise MbbenchError(
            f"toy: the imbalanced variant needs {len(IMBALANCED_SHARES)} behaviours, "
            f"got {config.n_behaviours}"
        )
