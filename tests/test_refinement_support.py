"""The refinement judges two clusters on the states both cover: one behaviour seen in two regions
of the state space stays one behaviour (Ant's episodes that fall early and those that do not),
while two behaviours that share a region are still told apart.

Planted data: behaviour 0's episodes start near the origin and drift to +4 or to -4 on the first
state dimension; behaviour 1 goes either way with another policy. Both act by a = sin(3 s_0 +
2 W s) + noise, so a policy learned on one region cannot guess the actions of the other."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mbbench.data import Trajectories
from mbbench.methods import make_method
from mbbench.methods.blocks.refinement import Refinement
from mbbench.methods.blocks.state_support import overlap_weight
from mbbench.metrics import adjusted_rand_index

EPISODES, LENGTH, STATE_DIM, ACTION_DIM = 40, 60, 4, 2


def two_region_dataset(seed: int = 0) -> tuple[Trajectories, np.ndarray]:
    """(the planted dataset, the region (+1 / -1) each episode ends in)."""
    rng = np.random.default_rng(seed)
    weights = rng.normal(size=(2, STATE_DIM, ACTION_DIM))
    n = 3 * EPISODES
    region = np.r_[np.ones(EPISODES), -np.ones(EPISODES), rng.choice([-1.0, 1.0], EPISODES)]
    behaviour = np.r_[np.zeros(2 * EPISODES, dtype=int), np.ones(EPISODES, dtype=int)]
    drift = np.clip((np.arange(LENGTH) - 15) / 15, 0, 1) * 4  # 15 shared steps, then apart
    centre = np.zeros((n, LENGTH, STATE_DIM))
    centre[:, :, 0] = region[:, None] * drift
    states = centre + rng.normal(scale=0.5, size=centre.shape)
    drive = 3 * states[..., :1] + 2 * np.einsum("eld,eda->ela", states, weights[behaviour])
    actions = np.sin(drive) + rng.normal(scale=0.3, size=(n, LENGTH, ACTION_DIM))
    starts = np.arange(n + 1) * LENGTH
    truncations = np.zeros(n * LENGTH, dtype=bool)
    truncations[starts[1:] - 1] = True
    flat = states.reshape(-1, STATE_DIM)
    data = Trajectories.from_arrays(flat, actions.reshape(-1, ACTION_DIM), np.zeros(n * LENGTH),
                                    flat, np.zeros(n * LENGTH, dtype=bool), truncations, starts,
                                    behaviour)
    return data, region


@pytest.fixture(scope="module")
def planted():
    return two_region_dataset()


@pytest.mark.slow
def test_one_behaviour_in_two_regions_measures_as_one(planted):
    data, region = planted
    method = make_method("behaviour-aware-refined")
    refinement = Refinement(data, method.settings(data.n_episodes), np.random.default_rng(0),
                            torch.Generator().manual_seed(0))
    units = np.where(data.labels == 0, (region > 0).astype(int), 2)  # behaviour 0 cut by region
    divergence = refinement.held_out_divergence(units, 3)[0]
    # the two halves of behaviour 0 differ by well under the line (0.3 of the other behaviour),
    # while behaviour 1, which shares both regions with it, is far above every line
    assert divergence[0, 1] < 0.2 * min(divergence[0, 2], divergence[1, 2])
    assert min(divergence[0, 2], divergence[1, 2]) > method.split_divergence


@pytest.mark.slow
def test_one_behaviour_cut_by_region_is_joined_and_the_other_stays_apart(planted):
    data, region = planted
    by_region = np.where(data.labels == 0, 2 + (region > 0), data.labels)
    labels = make_method("behaviour-aware-refined").refine(data, by_region, seed=0)
    assert adjusted_rand_index(data.labels, labels) == 1.0


def test_the_overlap_weight_is_one_where_both_clusters_are_as_likely():
    log_odds = np.log([[0.5, 0.5], [0.9, 0.1], [0.01, 0.99]])
    weight = overlap_weight(log_odds, np.array([0, 0, 1]))
    np.testing.assert_allclose(weight, [[1, 1], [1, 1 / 9], [0.01 / 0.99, 1]])
