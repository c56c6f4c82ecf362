import numpy as np
import pytest

from mbbench.data import Trajectories, episode_starts_from_ends
from mbbench.errors import DataValidationError
from tests.conftest import make_arrays


def test_sizes_and_lengths():
    data = Trajectories(**make_arrays((3, 2, 4)))
    assert data.n_transitions == 9
    assert data.n_episodes == 3
    np.testing.assert_array_equal(data.episode_lengths, [3, 2, 4])
    np.testing.assert_array_equal(data.episode_index, [0, 0, 0, 1, 1, 2, 2, 2, 2])


def test_episode_reductions_match_python_loop():
    data = Trajectories(**make_arrays((3, 2, 4), act_dim=3))
    means = data.episode_mean(data.actions)
    expected = [ep.actions.astype(np.float64).mean(axis=0) for ep in data.iter_episodes()]
    np.testing.assert_allclose(means, expected, rtol=1e-6)
    np.testing.assert_allclose(
        data.episode_returns, [ep.rewards.sum() for ep in data.iter_episodes()], rtol=1e-6
    )


def test_broadcast_and_step_labels():
    data = Trajectories(**make_arrays((2, 3)))
    np.testing.assert_array_equal(data.step_labels(), [0, 0, 1, 1, 1])
    with pytest.raises(DataValidationError, match="3 rows, dataset has 2 episodes"):
        data.broadcast(np.zeros(3))


def test_select_episodes_by_index_and_mask():
    data = Trajectories(**make_arrays((3, 2, 4)))
    picked = data.select_episodes([2, 0])
    np.testing.assert_array_equal(picked.episode_lengths, [4, 3])
    np.testing.assert_array_equal(picked.labels, [2, 0])
    np.testing.assert_array_equal(picked.actions[:4], data.actions[5:9])
    np.testing.assert_array_equal(picked.actions[4:], data.actions[0:3])
    masked = data.select_episodes(np.array([False, True, False]))
    np.testing.assert_array_equal(masked.observations, data.observations[3:5])
    with pytest.raises(DataValidationError, match="out of range"):
        data.select_episodes([3])
    with pytest.raises(DataValidationError, match="selection is empty"):
        data.select_episodes(np.zeros(3, dtype=bool))
    with pytest.raises(DataValidationError, match="mask has shape"):
        data.select_episodes(np.zeros(2, dtype=bool))


def test_concatenate_round_trips_a_split():
    data = Trajectories(**make_arrays((3, 2, 4)))
    joined = Trajectories.concatenate([data.select_episodes([0]), data.select_episodes([1, 2])])
    assert joined.sha256() == data.sha256()
    with pytest.raises(DataValidationError, match="nothing to concatenate"):
        Trajectories.concatenate([])


def test_iter_episodes_yields_views():
    data = Trajectories(**make_arrays((3, 2)))
    episodes = list(data.iter_episodes())
    assert [len(ep.rewards) for ep in episodes] == [3, 2]
    assert episodes[1].observations.base is not None


def test_sha256_is_stable_and_sensitive():
    a = Trajectories(**make_arrays((3, 2)))
    b = Trajectories(**make_arrays((3, 2)))
    assert a.sha256() == b.sha256()
    assert len(a.sha256()) == 64
    assert a.with_metadata(note="x").sha256() == a.sha256(), "metadata is not hashed"
    assert a.with_labels(np.array([1, 0])).sha256() != a.sha256()
    arrays = make_arrays((3, 2))
    arrays["rewards"][0] += 1e-3
    assert Trajectories(**arrays).sha256() != a.sha256()


def test_sha256_follows_the_documented_layout():
    """The canonical byte layout is part of the dataset contract: changing it breaks manifests."""
    import hashlib

    arrays = {
        "observations": np.arange(6, dtype=np.float32).reshape(3, 2),
        "actions": np.ones((3, 1), dtype=np.float32),
        "rewards": np.array([1, 2, 3], dtype=np.float32),
        "next_observations": np.arange(6, dtype=np.float32).reshape(3, 2) + 2,
        "terminations": np.array([False, False, True]),
        "truncations": np.zeros(3, dtype=bool),
        "episode_starts": np.array([0, 1, 3], dtype=np.int64),
        "labels": np.array([0, 1], dtype=np.int64),
    }
    expected = hashlib.sha256()
    for name in ["observations", "actions", "rewards", "next_observations", "terminations",
                 "truncations", "episode_starts", "labels"]:
        a = arrays[name]
        expected.update(f"{name}|{a.dtype.newbyteorder('<').str}|"
                        f"{','.join(map(str, a.shape))}\n".encode())
        expected.update(a.astype(a.dtype.newbyteorder("<")).tobytes())
    assert Trajectories(**arrays).sha256() == expected.hexdigest()


def test_from_arrays_casts_and_defaults_labels():
    arrays = make_arrays((2, 2))
    arrays = {k: v.astype(np.float64) if v.dtype == np.float32 else v for k, v in arrays.items()}
    arrays["terminations"] = arrays["terminations"].astype(np.int8)
    del arrays["labels"]
    data = Trajectories.from_arrays(**arrays)
    assert data.observations.dtype == np.float32
    assert data.terminations.dtype == np.bool_
    np.testing.assert_array_equal(data.labels, [-1, -1])
    assert not data.has_labels


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda a: a.update(actions=a["actions"][:-1]),
         "actions: has 4 rows but observations has 5"),
        (lambda a: a.update(rewards=a["rewards"][:, None]), "rewards: expected a 1-d array"),
        (lambda a: a.update(next_observations=a["next_observations"][:, :1]),
         "next_observations: shape"),
        (lambda a: a.update(episode_starts=np.array([0, 3], dtype=np.int64)),
         "episode_starts: must run from 0 to N=5"),
        (lambda a: a.update(episode_starts=np.array([0, 3, 3, 5], dtype=np.int64),
                            labels=np.zeros(3, dtype=np.int64)),
         "episode 1 is empty"),
        (lambda a: a.update(episode_starts=np.array([0], dtype=np.int64)),
         "at least two offsets"),
        (lambda a: a.update(labels=np.zeros(3, dtype=np.int64)),
         "labels: has 3 entries but there are 2 episodes"),
        (lambda a: a.update(labels=np.array([0, -2], dtype=np.int64)), "labels: must be >= 0"),
        (lambda a: a["observations"].__setitem__((1, 0), np.nan),
         "observations: 1 rows hold NaN or inf \\(first at row 1\\)"),
        (lambda a: a["actions"].__setitem__((4, 0), np.inf), "actions: 1 rows hold NaN or inf"),
        (lambda a: a.update(actions=a["actions"].astype(np.float64)),
         "actions: expected dtype float32, got float64"),
        (lambda a: a.update(terminations=a["terminations"].astype(np.int64)),
         "terminations: expected dtype bool"),
        (lambda a: a.update(observations=list(a["observations"])), "expected a numpy array"),
        (lambda a: a["terminations"].__setitem__(0, True), "row 0 ends an episode"),
    ],
)
def test_validation_errors_name_the_field(mutate, message):
    arrays = make_arrays((3, 2))
    mutate(arrays)
    with pytest.raises(DataValidationError, match=message):
        Trajectories(**arrays)


def test_empty_dataset_is_rejected():
    arrays = make_arrays((3,))
    arrays = {k: (v[:0] if k not in ("episode_starts", "labels") else v) for k, v in arrays.items()}
    with pytest.raises(DataValidationError, match="no transitions"):
        Trajectories(**arrays)


def test_from_arrays_rejects_strings_and_fractional_offsets():
    arrays = make_arrays((2, 2))
    with pytest.raises(DataValidationError, match="observations: expected numbers"):
        Trajectories.from_arrays(**{**arrays, "observations": np.array([["a", "b"]] * 4)})
    with pytest.raises(DataValidationError, match="episode_starts: expected integers"):
        Trajectories.from_arrays(**{**arrays, "episode_starts": np.array([0, 1.5, 4])})
    with pytest.raises(DataValidationError, match="terminations: flags must be boolean"):
        Trajectories.from_arrays(**{**arrays, "terminations": np.array([0, 2, 0, 0])})


def test_episode_starts_from_ends_keeps_trailing_partial_episode():
    np.testing.assert_array_equal(episode_starts_from_ends([0, 1, 0, 0, 1]), [0, 2, 5])
    np.testing.assert_array_equal(episode_starts_from_ends([0, 1, 0]), [0, 2, 3])


@pytest.mark.parametrize("block_rows", [1, 2, 3, 7, 4096])
def test_segment_sums_match_reduceat_for_any_block_size(block_rows):
    from mbbench.data import segment_sums

    rng = np.random.default_rng(0)
    lengths = rng.integers(1, 6, size=20)
    starts = np.concatenate([[0], np.cumsum(lengths)])
    values = rng.standard_normal((starts[-1], 3)).astype(np.float32)
    expected = np.add.reduceat(values, starts[:-1], axis=0, dtype=np.float64)
    np.testing.assert_allclose(segment_sums(values, starts, block_rows), expected, rtol=1e-12)
    np.testing.assert_allclose(segment_sums(values[:, 0], starts, block_rows), expected[:, 0])
