"""Unit tests of each step of the behaviour-aware clustering (section 5)."""

import numpy as np
import pytest

from mbbench.methods.behaviour_aware import seed_set as seed_module
from mbbench.methods.behaviour_aware.last_cluster import is_last_cluster
from mbbench.methods.behaviour_aware.negatives import Pools, sample_negatives
from mbbench.methods.behaviour_aware.seed_set import monte_carlo_search, seed_set
from mbbench.methods.behaviour_aware.threshold import adaptive_threshold


def planted(seed=0, n=600, dense=120, dims=4):
    rng = np.random.default_rng(seed)
    points = rng.uniform(0, 10, size=(n, dims))
    members = rng.choice(n, dense, replace=False)
    points[members] = 5 + rng.normal(0, 0.05, size=(dense, dims))
    return points.astype(np.float32), set(members.tolist())


@pytest.mark.parametrize("matrix_limit", [10**6, 0])
def test_mcs_finds_the_densest_planted_subset(monkeypatch, matrix_limit):
    monkeypatch.setattr(seed_module, "MATRIX_LIMIT", matrix_limit)
    points, members = planted()
    found = monte_carlo_search(points, np.random.default_rng(1), z=200_000, g=6)
    assert len(set(found.tolist())) == 6
    assert set(found.tolist()) <= members


def test_mcs_is_deterministic_and_handles_tiny_inputs():
    points, _ = planted()
    a = monte_carlo_search(points, np.random.default_rng(3), z=50_000, g=6)
    b = monte_carlo_search(points, np.random.default_rng(3), z=50_000, g=6)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(monte_carlo_search(points[:4], np.random.default_rng(0)),
                                  np.arange(4))


def test_seed_set_takes_the_g2_nearest_to_the_centroid():
    points, members = planted()
    seed = seed_set(points, np.random.default_rng(1), z=200_000, g=6, g2=60)
    assert seed.size == 60 and set(seed.tolist()) <= members


@pytest.mark.parametrize("method", ["kde", "poly"])
def test_threshold_splits_a_bimodal_sample_at_its_valley(method):
    rng = np.random.default_rng(0)
    probs = np.concatenate([rng.normal(0.2, 0.05, 500), rng.normal(0.85, 0.04, 150)])
    threshold = adaptive_threshold(np.clip(probs, 0, 1), method=method)
    assert threshold.value is not None and 0.35 < threshold.value < 0.7


def test_valley_rules_pick_rightmost_or_deepest():
    rng = np.random.default_rng(1)
    probs = np.concatenate([rng.normal(0.15, 0.03, 400), rng.normal(0.5, 0.03, 60),
                            rng.normal(0.85, 0.03, 400)])
    rightmost = adaptive_threshold(probs, valley="rightmost").value
    deepest = adaptive_threshold(probs, valley="deepest").value
    assert 0.55 < rightmost < 0.8
    assert rightmost != deepest


def test_last_cluster_check_fires_on_a_unimodal_sample():
    rng = np.random.default_rng(2)
    unimodal = np.clip(rng.normal(0.8, 0.05, 400), 0, 1)
    threshold = adaptive_threshold(unimodal)
    assert threshold.value is None
    assert is_last_cluster(threshold.value, 0, 400, 0.01)
    assert adaptive_threshold(np.full(50, 0.7)).value is None  # degenerate: all equal


def test_last_cluster_check_fires_on_a_tiny_lower_mode():
    assert is_last_cluster(0.5, n_lower=3, n_total=1000, last_cluster_share=0.01)
    assert is_last_cluster(0.5, n_lower=5, n_total=100, last_cluster_share=0.01, min_lower=6)
    assert not is_last_cluster(0.5, n_lower=30, n_total=1000, last_cluster_share=0.01)


def _identifiable_pools(n=1000, seed_rows=200):
    """States/actions whose values name their row, so a negative's source is readable."""
    rows = np.arange(n, dtype=np.float32)
    states = np.stack([rows, rows + 0.5], axis=1)
    actions = -rows[:, None] - 1.0
    low = np.array([-5000, -5000, -5000], dtype=np.float32)
    high = np.array([5000, 5000, 5000], dtype=np.float32)
    pools = Pools(np.arange(seed_rows), np.arange(seed_rows, n), low, high)
    return states, actions, pools


def _source(values, n):
    """Row index a value came from, or -1 when it is not one of the dataset's values."""
    rounded = np.round(values)
    ok = (np.abs(values - rounded) < 1e-6) & (rounded >= 0) & (rounded < n)
    return np.where(ok, rounded, -1).astype(int)


def test_negative_sampler_kinds_have_documented_shares_and_ranges():
    n, seed_rows = 1000, 200
    states, actions, pools = _identifiable_pools(n, seed_rows)
    negatives, kinds = sample_negatives(np.random.default_rng(0), 30_000, states, actions,
                                        pools, (0.5, 0.3, 0.2))
    np.testing.assert_allclose(np.bincount(kinds) / kinds.size, [0.5, 0.3, 0.2], atol=0.015)
    state_row = _source(negatives[:, 0], n)
    action_row = _source(-negatives[:, 2] - 1.0, n)
    real_state, real_action = state_row >= 0, action_row >= 0
    # (a) one side from the seed, the other from the unlabelled rows, never both real-seed
    a = kinds == 0
    seed_side_state = a & (state_row < seed_rows) & real_state
    assert np.all(real_state[a] & real_action[a])
    assert np.all(action_row[seed_side_state] >= seed_rows)
    assert np.all(state_row[a & ~seed_side_state] >= seed_rows)
    assert np.all(action_row[a & ~seed_side_state] < seed_rows)
    assert 0.45 < seed_side_state[a].mean() < 0.55
    # (b) exactly one side real; (c) neither side real, all inside the box
    b, c = kinds == 1, kinds == 2
    assert np.all(real_state[b] ^ real_action[b])
    assert 0.45 < real_state[b].mean() < 0.55
    assert not (real_state[c] | real_action[c]).any()
    assert np.all((negatives >= pools.low) & (negatives <= pools.high))


def test_negative_sampler_without_unlabelled_rows_uses_no_kind_a():
    states, actions, pools = _identifiable_pools()
    only_seed = Pools(pools.seed_rows, np.array([], dtype=np.int64), pools.low, pools.high)
    _, kinds = sample_negatives(np.random.default_rng(0), 5000, states, actions, only_seed,
                                (0.5, 0.3, 0.2))
    assert not (kinds == 0).any()
    np.testing.assert_allclose(np.bincount(kinds, minlength=3)[1:] / 5000, [0.8, 0.2], atol=0.02)


def test_smaller_kde_bandwidth_resolves_a_valley_scott_smooths_away():
    rng = np.random.default_rng(2)
    probs = np.clip(np.concatenate([rng.normal(0.18, 0.07, 120), rng.normal(0.45, 0.08, 24)]),
                    0, 1)
    scott = adaptive_threshold(probs)
    narrow = adaptive_threshold(probs, bandwidth=0.5)
    assert scott.value is None  # the small upper mode is only a shoulder at Scott's bandwidth
    assert narrow.value is not None and 0.25 < narrow.value < 0.45
