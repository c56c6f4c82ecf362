"""behaviour-aware-refined: the refinement splits merged behaviours, merges or dissolves spurious
clusters, and leaves a correct clustering alone (planted labels on the toy)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from mbbench.errors import MbbenchError
from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.methods import make_method
from mbbench.methods.blocks.refinement import Refinement
from mbbench.metrics import adjusted_rand_index

#: Behaviours 0.6 apart: distinct as policies too (held-out divergence well above the split
#: threshold), where the default toy's 0.25 separates them by TAAT only.
EASY = ToyConfig(separation=0.6)


@pytest.fixture(scope="module")
def easy_toy():
    return make_toy_dataset(EASY)


def refine(data, labels, seed=0, **params):
    return make_method("behaviour-aware-refined", params).refine(data, labels, seed)


@pytest.mark.slow
def test_a_correct_clustering_of_the_easy_toy_is_left_alone(easy_toy):
    labels = refine(easy_toy, easy_toy.labels)
    assert adjusted_rand_index(easy_toy.labels, labels) == 1.0


@pytest.mark.slow
def test_a_merged_pair_is_split(easy_toy):
    merged = np.where(easy_toy.labels == 1, 0, easy_toy.labels)
    labels = refine(easy_toy, merged)
    assert np.unique(labels).size == 6
    assert adjusted_rand_index(easy_toy.labels, labels) == 1.0


@pytest.mark.slow
def test_a_spurious_cluster_is_merged_and_a_tiny_one_dissolved(easy_toy):
    planted = easy_toy.labels.copy()
    planted[np.flatnonzero(easy_toy.labels == 2)[:20]] = 6  # half of behaviour 2 apart
    planted[np.flatnonzero(easy_toy.labels == 3)[:3]] = 7  # 3 trajectories: under min_cluster
    labels = refine(easy_toy, planted)
    assert np.unique(labels).size == 6
    assert adjusted_rand_index(easy_toy.labels, labels) == 1.0


def test_nothing_to_judge_is_one_cluster_or_only_clusters_too_small_for_a_policy():
    method = make_method("behaviour-aware-refined")  # split_min 20: judged from 10
    assert method.nothing_to_judge(np.zeros(50, dtype=np.int64))
    assert method.nothing_to_judge(np.arange(62) // 7)  # nine fragments of 6-7
    assert not method.nothing_to_judge(np.r_[np.zeros(10), np.arange(40) // 5])
    assert not method.nothing_to_judge(np.arange(40) // 20)


@pytest.mark.slow
@pytest.mark.parametrize("extracted", [
    lambda n: np.zeros(n, dtype=np.int64),  # one cluster: no scale for the line
    lambda n: np.arange(n) // 8,  # fragments of 8, under the 10 a held-out policy needs
], ids=["one-cluster", "only-small-clusters"])
def test_an_extraction_with_nothing_to_judge_restarts_from_taat_kmeans(easy_toy, monkeypatch,
                                                                       extracted):
    """An extraction that finds one cluster leaves the relative line no scale, and one of only
    small clusters leaves no rule that could join them: the refinement starts from
    pg-kmeans-refined's TAAT k-means instead, and recovers the six behaviours
    (pg-kmeans-refined given behaviour-aware-refined's batch and second cut, the settings they
    differ in, so that the two runs are the same refinement from the same start)."""
    from mbbench.methods.behaviour_aware.method import BehaviourAware

    monkeypatch.setattr(BehaviourAware, "fit_predict",
                        lambda self, data, n_clusters=None, seed=0: extracted(data.n_episodes))
    labels = make_method("behaviour-aware-refined").fit_predict(easy_toy, seed=1)
    np.testing.assert_array_equal(
        labels, make_method("pg-kmeans-refined", {"refine_batch_size": 256,
                                                  "mixture_second_cut": True}).fit_predict(
            easy_toy, seed=1))
    assert adjusted_rand_index(easy_toy.labels, labels) == 1.0


def merge_once(data, labels, seed=0):
    """One merge step of the refinement on ``labels``: (merged labels, its log record)."""
    method = make_method("behaviour-aware-refined")
    refinement = Refinement(data, method.settings(data.n_episodes), np.random.default_rng(seed),
                            torch.Generator().manual_seed(seed))
    merged, _ = refinement.merge(labels)
    return merged, refinement.log[-1]


@pytest.mark.slow
def test_a_small_cluster_of_three_behaviours_is_dissolved_into_them(easy_toy):
    """9 trajectories, 3 of each of three behaviours: above the dissolve minimum (8 of 240),
    under the 10 the held-out test needs; each goes back to its own behaviour."""
    planted = easy_toy.labels.copy()
    rng = np.random.default_rng(0)
    for b in (0, 1, 2):
        planted[rng.choice(np.flatnonzero(easy_toy.labels == b), 3, replace=False)] = 6
    merged, record = merge_once(easy_toy, planted)
    (verdict,) = record["small"]
    assert verdict["cluster"] == 6 and verdict["size"] == 9
    assert verdict["explained"] > 0.5 and verdict["dissolved"]
    assert adjusted_rand_index(easy_toy.labels, merged) == 1.0


@pytest.mark.slow
def test_a_fragment_its_behaviour_fits_unevenly_joins_it():
    """Two behaviours of one noise level (TriFinger's pair, in small), and 9 trajectories of
    behaviour 0 with 1.2 times its action noise (its failed pushes): behaviour 0's held-out
    policy explains none of them as well as its own trajectories, yet they sit far nearer it
    than behaviour 1, so they go back to it. The share rule alone keeps them apart."""
    pair = make_toy_dataset(ToyConfig(n_behaviours=2, separation=1.0, quality_spread=0.0))
    planted = pair.labels.copy()
    noisy = np.random.default_rng(0).choice(np.flatnonzero(pair.labels == 0), 9, replace=False)
    planted[noisy] = 2
    steps = np.isin(pair.episode_index, noisy)
    actions = pair.actions.copy()
    actions[steps] += np.random.default_rng(1).normal(0.0, 0.7 * EASY.sigma, actions[steps].shape)
    data = dataclasses.replace(pair, actions=actions.astype(pair.actions.dtype))
    merged, record = merge_once(data, planted)
    (verdict,) = record["small"]
    assert verdict["size"] == 9 and verdict["explained"] < 0.5
    deficit, next_deficit = verdict["deficits"]
    assert deficit < 0.3 * next_deficit and verdict["dissolved"], verdict
    assert adjusted_rand_index(pair.labels, merged) == 1.0


@pytest.mark.slow
def test_small_behaviours_of_their_own_stand(easy_toy):
    """The imbalanced toy's two 8-trajectory behaviours: judged, and kept."""
    imbalanced = make_toy_dataset(EASY, "imbalanced")
    merged, record = merge_once(imbalanced, imbalanced.labels)
    assert [v["size"] for v in record["small"]] == [8, 8]
    assert not any(v["dissolved"] for v in record["small"])
    assert adjusted_rand_index(imbalanced.labels, merged) == 1.0


@pytest.fixture(scope="module")
def fragmented_toy():
    """The easy toy with 36 trajectories a behaviour, behaviour 3 planted as four fragments of
    9: each under the 10 the held-out test needs, none with a larger cluster of its behaviour
    to dissolve into."""
    toy = make_toy_dataset(dataclasses.replace(EASY, episodes_per_behaviour=36))
    planted = toy.labels.copy()
    planted[toy.labels == 3] = np.array([3, 6, 7, 8])[np.arange(36) % 4]
    return toy, planted


@pytest.mark.slow
def test_one_behaviour_in_small_fragments_is_joined(fragmented_toy):
    """No larger cluster explains the fragments, but each sits far nearer the others than any
    larger one, so they join."""
    toy, planted = fragmented_toy
    merged, record = merge_once(toy, planted)
    verdicts = [v for v in record["small"] if "cluster" in v]
    assert [v["size"] for v in verdicts] == [9, 9, 9, 9]
    assert not any(v["dissolved"] for v in verdicts)
    assert sorted(record["small"][-1]["joined"]) == [6, 7, 8]
    assert adjusted_rand_index(toy.labels, merged) == 1.0


@pytest.mark.slow
def test_small_fragments_stand_apart_without_the_pair_test(fragmented_toy):
    toy, planted = fragmented_toy
    method = make_method("behaviour-aware-refined", {"small_pairs": False})
    refinement = Refinement(toy, method.settings(toy.n_episodes), np.random.default_rng(0),
                            torch.Generator().manual_seed(0))
    merged, _ = refinement.merge(planted)
    assert np.unique(merged).size == 9


def test_a_small_dataset_splits_off_behaviours_as_small_as_its_cluster_minimum():
    """Halves need split_min (20) trajectories, or on a small dataset the cluster minimum, so
    the fresh suite's 8-trajectory behaviours can be split apart; 20 stays on large ones."""
    method = make_method("behaviour-aware-refined")
    assert method.settings(144).split_min == 5 and method.settings(240).split_min == 8
    assert method.settings(3000).split_min == 20
    assert method.settings(144).judge_min == method.settings(3000).judge_min == 10


@pytest.mark.slow
def test_two_small_behaviours_in_one_cluster_are_split_on_a_small_dataset():
    """The imbalanced easy toy (144 trajectories) with its two 8-trajectory behaviours as one
    cluster of 16: under split_min = 20 it could not be proposed (it needs 40). Now its split
    is judged on every seed and stands on most: held-out policies of 4 trajectories each are
    noisy judges (measured: 3 of 4 seeds)."""
    imbalanced = make_toy_dataset(EASY, "imbalanced")
    joined = np.where(imbalanced.labels == 5, 4, imbalanced.labels)
    stood = 0
    for seed in range(4):
        refinement = Refinement(imbalanced, make_method("behaviour-aware-refined").settings(
            imbalanced.n_episodes), np.random.default_rng(seed),
            torch.Generator().manual_seed(seed))
        labels, policies = refinement.reassign(joined)
        refinement.merge(labels)  # the scale the split is judged against
        units, parent = refinement.propose_splits(labels, policies, np.arange(labels.max() + 1))
        split, _ = refinement.split(units, parent)
        (verdict,) = [d for d in refinement.log[-1]["decisions"] if d["sizes"] == [8, 8]]
        stood += verdict["split"]
        if verdict["split"]:
            assert adjusted_rand_index(imbalanced.labels, split) == 1.0
    assert stood >= 3


@pytest.mark.slow
def test_decisions_and_their_evidence_go_to_the_diagnostics(easy_toy, tmp_path):
    planted = easy_toy.labels.copy()
    planted[np.flatnonzero(easy_toy.labels == 3)[:3]] = 6
    labels = refine(easy_toy, planted, diagnostics=str(tmp_path), refine_rounds=1,
                    refine_pg_rounds=2, refine_steps=50, refine_test_steps=100)
    report = json.loads((tmp_path / "refinement.json").read_text())
    assert report["extracted_k"] == 7 and report["refined_k"] == np.unique(labels).size
    steps = [d.get("step") for d in report["decisions"]]
    assert steps[:3] == ["absorb", "merge", "split"]
    merge = report["decisions"][1]
    assert len(merge["divergence"]) == 6 and merge["sizes"] == [40] * 6
    assert np.shape(merge["lines"]) == (6, 6)  # each pair's line beside its divergence
    split = report["decisions"][2]
    assert split["cut"] == "2-means"
    assert all({"divergence", "line", "split"} <= set(d) for d in split["decisions"])
    refused = {d["cluster"] for d in split["decisions"] if not d["split"]}
    assert refused  # six pure behaviours: no split of theirs stands
    # the mixture's proposals follow, for none but the clusters whose 2-means cut was refused
    second = report["decisions"][3]
    assert second["step"] == "split" and second["cut"] == "mixture"
    assert {d["cluster"] for d in second["decisions"]} <= refused


@pytest.mark.slow
def test_it_is_deterministic_and_keeps_the_extraction_of_behaviour_aware():
    toy = make_toy_dataset(ToyConfig(episodes_per_behaviour=12))
    fast = {"refine_rounds": 1, "refine_pg_rounds": 2, "refine_steps": 30,
            "refine_test_steps": 60, "z": 2000, "train_steps": 60}
    refined = make_method("behaviour-aware-refined", fast)
    first = refined.fit_predict(toy, seed=3)
    np.testing.assert_array_equal(first, refined.fit_predict(toy, seed=3))
    extraction = {k: v for k, v in fast.items() if not k.startswith("refine")}
    extractor = make_method("behaviour-aware", extraction)
    assert refined.extraction_params() == extractor.identity_params()[0]
    # the refinement draws from its own random stream: fed the extraction it continues to the
    # same labels (what `mbbench run --reuse-extractions` rests on)
    np.testing.assert_array_equal(
        first, refined.continue_from_extraction(toy, extractor.fit_predict(toy, seed=3), seed=3))


def test_the_line_between_one_and_two_behaviours_scales_with_the_dataset():
    """0.15 apart is one behaviour where the others are 1.0 away (Pen, Hammer: a behaviour
    whose episodes fill two parts of the state space), two where they are 0.2 away (Hopper
    noisy); under the floor always one; with no third cluster only the floor applies."""
    from mbbench.methods.blocks.refinement import pair_lines, two_behaviour_line

    settings = make_method("behaviour-aware-refined").settings(600)
    floor = settings.merge_divergence
    assert two_behaviour_line(1.0, settings, floor) == pytest.approx(0.3)
    assert two_behaviour_line(0.1, settings, floor) == floor == 0.04
    assert two_behaviour_line(np.inf, settings, floor) == settings.split_divergence
    far = np.array([[0, 0.15, 1.0], [0.15, 0, 1.1], [1.0, 1.1, 0]])
    lines = pair_lines(far, np.zeros(3, bool), settings, floor)
    assert far[0, 1] < lines[0, 1] == pytest.approx(0.3)  # one behaviour
    near = np.where(far > 0.5, 0.2, far)
    assert near[0, 1] >= pair_lines(near, np.zeros(3, bool), settings, floor)[0, 1]  # two
    # a small cluster sets no scale: with it the only third, the pair falls back to the floor
    assert pair_lines(far, np.array([False, False, True]), settings, floor)[0, 1] == floor
    assert pair_lines(far[:2, :2], np.zeros(2, bool), settings, floor)[0, 1] == floor


def test_the_floor_comes_down_only_where_every_cluster_is_close():
    """The floor is relative_divergence of the median divergence between clusters, within
    [merge_divergence_min, merge_divergence]: six behaviours as close as the noisy toy's
    (0.02-0.08 apart) get the bottom, fragments among far-apart behaviours keep the top; small
    clusters do not count."""
    from mbbench.methods.blocks.refinement import line_floor

    settings = make_method("behaviour-aware-refined").settings(600)
    rng = np.random.default_rng(0)
    close = rng.uniform(0.02, 0.08, (6, 6))
    close = np.triu(close, 1) + np.triu(close, 1).T
    assert line_floor(close, np.zeros(6, bool), settings) == settings.merge_divergence_min
    fragments = np.array([[0, 0.03, 0.8, 0.9], [0.03, 0, 0.7, 1.0], [0.8, 0.7, 0, 0.9],
                          [0.9, 1.0, 0.9, 0]])
    assert line_floor(fragments, np.zeros(4, bool), settings) == settings.merge_divergence
    middle = np.full((3, 3), 0.1) - np.diag(np.full(3, 0.1))
    assert line_floor(middle, np.zeros(3, bool), settings) == pytest.approx(0.03)
    small = np.array([False, False, True, True])
    assert line_floor(fragments, small, settings) == settings.merge_divergence_min
    assert line_floor(np.zeros((1, 1)), np.zeros(1, bool), settings) == settings.merge_divergence


@pytest.fixture(scope="module")
def noisy_toy():
    """The toy's noisy variant: its nearest behaviours are 0.022-0.050 apart as held-out
    policies, one behaviour's halves at most about 0.016 (perf/refine_two_or_one.py)."""
    return make_toy_dataset(ToyConfig(), "noisy")


@pytest.mark.slow
def test_close_behaviours_over_the_floor_are_split(noisy_toy):
    """The two nearest behaviours planted as one cluster come apart: under the earlier floor
    (0.04) the refinement merged further, to K 2-4."""
    truth = noisy_toy.labels
    labels = refine(noisy_toy, np.where(truth == 1, 0, truth))
    assert np.unique(labels).size == 6
    assert adjusted_rand_index(truth, labels) >= 0.98


@pytest.mark.slow
def test_one_behaviour_in_random_halves_is_joined_over_the_lower_floor(noisy_toy):
    """The floor is low enough for the noisy toy's behaviours and still above one
    behaviour's halves: a behaviour cut at random into two clusters is one again."""
    truth = noisy_toy.labels
    cut = truth.copy()
    members = np.flatnonzero(truth == 0)
    cut[np.random.default_rng(0).choice(members, members.size // 2, replace=False)] = 6
    labels = refine(noisy_toy, cut)
    assert np.unique(labels).size == 6
    assert adjusted_rand_index(truth, labels) >= 0.98


def test_few_trajectories_get_more_sampled_steps_each():
    """A dataset of few trajectories is sampled until it holds 60,000 steps in all, so a
    held-out policy fits more than a few hundred rows; large datasets keep 64 per trajectory."""
    method = make_method("behaviour-aware-refined")
    assert method.settings(240).steps_per_trajectory == 250
    assert method.settings(600).steps_per_trajectory == 100
    assert method.settings(937).steps_per_trajectory == 65
    assert method.settings(3000).steps_per_trajectory == 64
    assert make_method("behaviour-aware-refined", {"refine_min_sampled_steps": 0}
                       ).settings(240).steps_per_trajectory == 64
    assert make_method("behaviour-aware-refined", {"refine_steps_per_trajectory": 0}
                       ).settings(240).steps_per_trajectory == 0  # every step stays every step
    data = make_toy_dataset(ToyConfig(episodes_per_behaviour=8))
    sample = Refinement(data, make_method("behaviour-aware-refined", {
        "refine_min_sampled_steps": 100 * data.n_episodes}).settings(data.n_episodes),
        np.random.default_rng(0), torch.Generator().manual_seed(0)).sample
    assert np.all(np.diff(sample.starts) == np.minimum(100, np.diff(data.episode_starts)))


def test_bad_settings_are_refused():
    with pytest.raises(MbbenchError, match="split_divergence"):
        make_method("behaviour-aware-refined", {"split_divergence": -1.0}).validate_params()
    with pytest.raises(MbbenchError, match="relative_divergence"):
        make_method("behaviour-aware-refined", {"relative_divergence": 0}).validate_params()


def test_a_split_rejected_once_is_not_proposed_again_for_nearly_the_same_cluster():
    data = make_toy_dataset(ToyConfig(episodes_per_behaviour=8))
    method = make_method("behaviour-aware-refined")
    refinement = Refinement(data, method.settings(data.n_episodes), np.random.default_rng(0),
                            torch.Generator().manual_seed(0))
    whole = np.arange(40)
    refinement.kept_whole.append(whole)
    assert refinement._judged_whole(whole)
    assert refinement._judged_whole(np.arange(2, 41))  # two boundary trajectories moved
    assert not refinement._judged_whole(np.arange(48))  # a cluster of 8 merged in
    assert not refinement._judged_whole(np.arange(40, 80))


def test_member_rows_of_overlapping_sets_draw_each_from_its_own():
    """A joint policy of two clusters learns from both clusters' rows: members may share rows,
    and every draw of a member stays inside its set."""
    from mbbench.methods.blocks.cluster_policies import MemberRows

    sets = [np.array([0, 1, 2]), np.array([2, 3]), np.array([1, 2, 3, 4])]
    draws = MemberRows.of_sets(sets).draw(200, torch.Generator().manual_seed(0))
    for member, rows in enumerate(sets):
        assert set(draws[member].tolist()) == set(rows.tolist())


def test_shared_trunk_members_differ_only_in_their_heads():
    """The refinement's policies share one trunk: scoring one member alone gives its slice of
    the batched pass, and a split's halves start as their cluster's policy with the trunk
    taken whole (heads by index)."""
    from mbbench.methods.blocks.cluster_policies import ClusterPolicies, StepSample
    from mbbench.methods.blocks.networks import SharedTrunkMLP

    generator = torch.Generator().manual_seed(0)
    net = SharedTrunkMLP(3, 5, 8, 2, generator, out_dim=2)
    x = torch.randn(3, 4, 5, generator=generator)
    assert torch.allclose(net.member(1, x[1]), net(x)[1], atol=1e-6)
    shared = torch.randn(4, 5, generator=generator)
    assert torch.allclose(net(shared)[2], net.member(2, shared), atol=1e-6)
    data = make_toy_dataset(ToyConfig(episodes_per_behaviour=4))
    sample = StepSample.of(data, 16, np.random.default_rng(0))
    source = ClusterPolicies(3, sample, 8, generator, 1e-3, shared_trunk=True)
    source.fit(data.labels % 3, 5, 16, generator)
    halves = ClusterPolicies(2, sample, 8, generator, 1e-3, shared_trunk=True)
    halves.start_from(source, np.array([2, 2]))
    fit = source.trajectory_fit()[:, [2, 2]]
    assert np.allclose(halves.trajectory_fit(), fit, atol=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("second_cut", [True, False])
def test_a_refused_first_cut_gets_the_mixtures_cut(easy_toy, monkeypatch, second_cut):
    """Two behaviours in one cluster, and a first cut that crosses them (halves of random
    trajectories, as the TAAT 2-means crossed TriFinger's two pinches): its halves are one
    behaviour to the held-out test, so it is refused, and only the mixture's cut, the second
    proposal, splits the two apart."""
    monkeypatch.setattr(Refinement, "_two_way_taat",
                        lambda self, members: (np.arange(members.size) % 2).astype(np.int64))
    merged = np.where(easy_toy.labels == 1, 0, easy_toy.labels)
    labels = refine(easy_toy, merged, refine_rounds=1, refine_pg_rounds=2, refine_steps=50,
                    refine_test_steps=100, mixture_second_cut=second_cut)
    assert (adjusted_rand_index(easy_toy.labels, labels) == 1.0) is second_cut
