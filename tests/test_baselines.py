import numpy as np
import pytest
from sklearn.cluster import DBSCAN

from mbbench.baselines.dbscan import DBSCANTAAT
from mbbench.errors import MbbenchError
from mbbench.evaluation.evaluate import evaluate
from mbbench.features import standardise, taat
from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.methods import available_methods, make_method
from mbbench.metrics import adjusted_rand_index

PAPER_BASELINES = ["kmeans-actions", "kmeans-transitions", "kmeans-taat", "dbscan-taat"]


def test_all_baselines_registered():
    names = set(available_methods())
    assert set(PAPER_BASELINES + ["gmm-bic-taat", "hdbscan-taat"]) <= names
    assert all(available_methods()[m].needs_k for m in PAPER_BASELINES[:3])
    assert not available_methods()["dbscan-taat"].needs_k


def test_taat_beats_single_actions_as_in_the_paper(toy):
    taat_row = evaluate("kmeans-taat", toy)
    actions_row = evaluate("kmeans-actions", toy)
    assert taat_row.ari >= 0.95
    assert actions_row.ari < 0.3
    assert actions_row.label_level == "transition" and taat_row.label_level == "episode"


def test_kmeans_subsample_fit_keeps_quality(toy):
    full = make_method("kmeans-taat").fit_predict(toy, n_clusters=6)
    sub = make_method("kmeans-taat", {"max_fit_samples": 120}).fit_predict(toy, n_clusters=6)
    from mbbench.metrics import adjusted_rand_index
    assert adjusted_rand_index(full, sub) > 0.95


def test_model_selection_baselines_estimate_k(toy):
    assert evaluate("gmm-bic-taat", toy).k_estimated == 6
    row = evaluate("hdbscan-taat", toy)
    assert row.ari > 0.9


def test_dbscan_precomputed_graph_matches_plain_dbscan(toy):
    from sklearn.neighbors import NearestNeighbors

    features = taat(toy)
    graph = NearestNeighbors(radius=2.0).fit(features).radius_neighbors_graph(
        features, mode="distance", sort_results=True)
    for eps, min_samples in [(0.1, 1), (0.05, 5), (0.03, 10)]:
        plain = DBSCAN(eps=eps, min_samples=min_samples).fit(features).labels_
        pre = DBSCAN(eps=eps, min_samples=min_samples, metric="precomputed").fit(graph).labels_
        np.testing.assert_array_equal(plain, pre)


def test_dbscan_skips_exactly_the_grid_points_that_give_one_cluster(toy, monkeypatch):
    """Where every point is core and the eps-graph connected, DBSCAN itself returns one
    cluster without noise; the shortcut returns the same, and the choice is unchanged."""
    from sklearn.neighbors import NearestNeighbors

    from mbbench.baselines import dbscan

    features = taat(toy)
    graph = NearestNeighbors(radius=3.0).fit(features).radius_neighbors_graph(
        features, mode="distance", sort_results=True)
    with_self, skipped = dbscan._with_diagonal(graph), 0
    for eps in np.linspace(0.1, 3.0, 8):
        neighbours, connected = dbscan._reach(with_self, eps)
        for min_samples in (1, 5, 20, 200):
            fitted = DBSCAN(eps=eps, min_samples=min_samples, metric="precomputed").fit(graph)
            one_cluster = bool((fitted.labels_ == 0).all())
            shortcut = connected and neighbours.min() >= min_samples
            assert not shortcut or one_cluster, (eps, min_samples)
            skipped += shortcut
    assert skipped >= 4  # the large radii of the grid
    method = DBSCANTAAT(eps_max=3.0, n_eps=8, min_samples_max=6)
    fast = method.fit_predict(toy)
    monkeypatch.setattr(dbscan, "_reach", lambda graph, eps: (np.zeros(1), False))
    np.testing.assert_array_equal(method.fit_predict(toy), fast)


def test_dbscan_oracle_is_at_least_as_good_as_internal_choice():
    data = make_toy_dataset(ToyConfig(n_behaviours=3, separation=1.5, episodes_per_behaviour=20))
    internal = evaluate("dbscan-taat", data)
    oracle = evaluate("dbscan-taat", data, params={"selection": "oracle"})
    assert oracle.ari >= internal.ari - 1e-12
    assert oracle.ari > 0.9


def test_dbscan_rejects_unknown_selection(toy):
    row = evaluate("dbscan-taat", toy, params={"selection": "best"})
    assert row.status == "failed" and "selection must be one of" in row.error


def test_dbscan_oracle_takes_the_truth_only_as_an_argument(toy):
    method = DBSCANTAAT(selection="oracle", eps_min=0.005, eps_max=0.1, n_eps=10,
                        min_samples_max=5)
    assert method.uses_ground_truth and not DBSCANTAAT().uses_ground_truth
    with pytest.raises(MbbenchError, match="selection=oracle needs ground_truth="):
        method.fit_predict(toy)
    # The oracle follows the argument, not the data's labels: told the truth it scores at least
    # as well against the truth as when told a shuffled labelling.
    shuffled = np.random.default_rng(0).permutation(toy.labels)
    told_truth = method.fit_predict(toy, ground_truth=toy.labels)
    told_shuffled = method.fit_predict(toy, ground_truth=shuffled)
    weights = toy.episode_lengths
    assert (adjusted_rand_index(toy.labels, told_truth, weights)
            > adjusted_rand_index(toy.labels, told_shuffled, weights))


@pytest.mark.parametrize("kind", ["mean", "geomean", "std-l1"])
def test_taat_kinds(toy, kind):
    features = taat(toy, kind)
    assert features.shape == (toy.n_episodes, toy.act_dim)
    assert np.isfinite(features).all()


def test_geomean_equals_mean_for_constant_actions():
    data = make_toy_dataset(ToyConfig(n_behaviours=2, episodes_per_behaviour=3))
    const = data.actions.copy()
    const[:] = data.broadcast(np.arange(data.n_episodes) / 10.0)[:, None]
    from dataclasses import replace
    flat = replace(data, actions=const.astype(np.float32))
    np.testing.assert_allclose(taat(flat, "geomean"), taat(flat, "mean"), atol=1e-6)


def test_standardise_matches_the_textbook_formula_and_leaves_its_input_alone():
    rng = np.random.default_rng(0)
    x = (rng.standard_normal((500, 4)) * [1.0, 10.0, 1e-3, 0.0] + [5.0, -2.0, 0.0, 7.0])
    x = x.astype(np.float32)
    before = x.copy()
    z = standardise(x)
    x64 = x.astype(np.float64)
    expected = (x64 - x64.mean(0)) / np.where(x64.std(0) > 0, x64.std(0), 1.0)
    np.testing.assert_allclose(z, expected, rtol=1e-12, atol=1e-12)
    assert z.dtype == np.float64 and np.array_equal(x, before)
    assert np.all(z[:, 3] == 0.0)  # a constant column stays at zero


def test_kmeans_labels_do_not_depend_on_the_thread_count():
    """On this dataset and seed, unpinned Lloyd iterations give other labels with 2 threads."""
    from threadpoolctl import threadpool_limits

    from mbbench.catalog import load_dataset

    data = load_dataset("toy-imbalanced")
    method = make_method("kmeans-actions")
    with threadpool_limits(limits=2, user_api="openmp"):
        two = method.fit_predict(data, n_clusters=6, seed=1)
    with threadpool_limits(limits=1, user_api="openmp"):
        one = method.fit_predict(data, n_clusters=6, seed=1)
    np.testing.assert_array_equal(one, two)
