import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

from mbbench.data import Trajectories
from mbbench.metrics import adjusted_rand_index, majority_vote, score_labels
from tests.conftest import make_arrays


@pytest.mark.parametrize("seed", range(5))
def test_ari_matches_sklearn(seed):
    rng = np.random.default_rng(seed)
    a, b = rng.integers(0, 4, 300), rng.integers(0, 5, 300)
    assert adjusted_rand_index(a, b) == pytest.approx(adjusted_rand_score(a, b), abs=1e-12)


def test_weighted_ari_equals_ari_of_repeated_rows():
    rng = np.random.default_rng(0)
    a, b, w = rng.integers(0, 3, 50), rng.integers(0, 3, 50), rng.integers(1, 9, 50)
    expected = adjusted_rand_score(np.repeat(a, w), np.repeat(b, w))
    assert adjusted_rand_index(a, b, weights=w) == pytest.approx(expected, abs=1e-12)


def test_trivial_partitions():
    assert adjusted_rand_index(np.zeros(5), np.zeros(5)) == 1.0
    assert adjusted_rand_index(np.array([0, 0, 1, 1]), np.array([5, 5, 2, 2])) == 1.0


def test_majority_vote_breaks_ties_to_smallest_label():
    data = Trajectories(**make_arrays((3, 2)))
    np.testing.assert_array_equal(majority_vote(data, np.array([7, 7, 2, 4, 2])), [7, 2])


def test_score_labels_per_episode_and_per_step_agree(toy):
    rng = np.random.default_rng(0)
    pred = toy.labels.copy()
    flip = rng.random(toy.n_episodes) < 0.2
    pred[flip] = rng.integers(0, 6, flip.sum())
    per_episode = score_labels(toy, pred)
    per_step = score_labels(toy, toy.broadcast(pred))
    assert per_episode == pytest.approx(per_step)
    assert per_episode["ari"] == pytest.approx(
        adjusted_rand_score(toy.step_labels(), toy.broadcast(pred)))
    assert per_episode["k_true"] == 6


@pytest.mark.parametrize("seed", range(4))
def test_nmi_matches_sklearn_weighted_and_not(seed):
    from sklearn.metrics import normalized_mutual_info_score

    from mbbench.metrics import normalised_mutual_information

    rng = np.random.default_rng(seed)
    a, b, w = rng.integers(0, 3, 40), rng.integers(0, 4, 40), rng.integers(1, 6, 40)
    assert normalised_mutual_information(a, b) == pytest.approx(
        normalized_mutual_info_score(a, b), abs=1e-10)
    assert normalised_mutual_information(a, b, w) == pytest.approx(
        normalized_mutual_info_score(np.repeat(a, w), np.repeat(b, w)), abs=1e-10)
    assert normalised_mutual_information(np.zeros(5), np.zeros(5)) == 1.0
