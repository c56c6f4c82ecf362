import numpy as np
import pytest
from sklearn.cluster import KMeans
from sklearn.metrics import adjusted_rand_score

from mbbench.errors import MbbenchError
from mbbench.generate.toy import ToyConfig, behaviour_biases, make_toy_dataset
from mbbench.generate.variants import IMBALANCED_SHARES, add_noise, make_imbalanced


def test_labels_and_policy_table(toy):
    assert toy.n_behaviours == 6
    assert toy.summary()["episodes_per_label"] == {k: 40 for k in range(6)}
    assert [p["tier"] for p in toy.metadata["policies"]] == ["expert"] * 2 + [
        "intermediate"] * 2 + ["weak"] * 2
    assert toy.metadata["task"] == "toy"
    assert (toy.episode_lengths >= 60).all() and (toy.episode_lengths <= 140).all()


def test_deterministic_given_seed():
    assert make_toy_dataset().sha256() == make_toy_dataset().sha256()
    assert make_toy_dataset(ToyConfig(seed=1)).sha256() != make_toy_dataset().sha256()


def test_builds_fast():
    import time

    start = time.perf_counter()
    make_toy_dataset()
    assert time.perf_counter() - start < 1.0


def test_biases_are_separated_by_separation():
    biases = behaviour_biases(ToyConfig(separation=0.4))
    dists = np.linalg.norm(biases[:, None] - biases[None], axis=-1)[np.triu_indices(6, 1)]
    assert dists.min() == pytest.approx(0.4)
    close = behaviour_biases(ToyConfig(separation=0.4, pair_closeness=0.5))
    assert np.linalg.norm(close[0] - close[1]) == pytest.approx(0.2)


def test_separation_controls_taat_clusterability():
    """TAAT separates the behaviours while single actions overlap, as in the paper."""
    def taat_ari(separation):
        data = make_toy_dataset(ToyConfig(separation=separation))
        taat = data.episode_mean(data.actions)
        pred = KMeans(6, n_init=10, random_state=0).fit_predict(taat)
        return adjusted_rand_score(data.labels, pred)

    toy = make_toy_dataset()
    step_pred = KMeans(6, n_init=3, random_state=0).fit_predict(toy.actions)
    assert adjusted_rand_score(toy.step_labels(), step_pred) < 0.2
    assert taat_ari(0.25) > 0.95
    assert taat_ari(0.0) < 0.1


def test_imbalanced_shares_within_one_trajectory(toy):
    rng = np.random.default_rng(0)
    imbalanced = make_imbalanced(toy, rng)
    counts = np.bincount(imbalanced.labels)
    scale = counts[0] / IMBALANCED_SHARES[0]
    assert np.all(np.abs(counts - scale * np.array(IMBALANCED_SHARES)) <= 1)
    assert imbalanced.metadata["variant"] == "imbalanced"


def test_noise_is_bounded_and_consistent(toy):
    noisy = add_noise(toy, np.random.default_rng(0))
    np.testing.assert_array_equal(noisy.rewards, toy.rewards)
    np.testing.assert_array_equal(noisy.labels, toy.labels)
    span = toy.actions.max(0) - toy.actions.min(0)
    delta = noisy.actions - toy.actions
    assert np.all(np.abs(delta).std(0) > 0.02 * span)
    assert np.all(delta.std(0) < 0.2 * span)
    inner = np.ones(toy.n_transitions, bool)
    inner[toy.episode_starts[1:] - 1] = False
    rows = np.flatnonzero(inner)
    np.testing.assert_array_equal(noisy.next_observations[rows], noisy.observations[rows + 1])


def test_variant_errors():
    with pytest.raises(MbbenchError, match="needs 6 behaviours"):
        make_toy_dataset(ToyConfig(n_behaviours=2), "imbalanced")
    with pytest.raises(MbbenchError, match="unknown variant"):
        make_toy_dataset(variant="bogus")
