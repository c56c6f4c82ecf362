import pickle

import numpy as np
import pytest

from mbbench import d4rl_io
from mbbench.errors import DataValidationError, MbbenchError


def d4rl_dict(n_episodes=3, length=4, seed=0):
    rng = np.random.default_rng(seed)
    n = n_episodes * length
    timeouts = np.zeros(n, dtype=bool)
    timeouts[length - 1 :: length] = True
    return {
        "observations": rng.standard_normal((n, 3)),
        "actions": rng.uniform(-1, 1, (n, 2)),
        "rewards": rng.standard_normal(n),
        "terminals": np.zeros(n, dtype=bool),
        "timeouts": timeouts,
        "labels": np.repeat(np.arange(n_episodes), length),
    }


def test_npz_round_trip_is_identical(small_toy, tmp_path):
    path = d4rl_io.write_npz(small_toy, tmp_path / "toy.npz")
    back = d4rl_io.read_d4rl_file(path)
    assert back.sha256() == small_toy.sha256()
    assert back.metadata["policies"] == small_toy.metadata["policies"]


def test_import_derives_episodes_and_next_observations():
    fields = d4rl_dict()
    data = d4rl_io.from_d4rl_dict(fields)
    assert data.n_episodes == 3
    np.testing.assert_array_equal(data.labels, [0, 1, 2])
    np.testing.assert_array_equal(data.next_observations[0], data.observations[1])
    np.testing.assert_array_equal(data.next_observations[3], data.observations[3])
    assert data.metadata["next_observations"] == "derived"


def test_import_accepts_per_episode_labels_and_no_labels():
    fields = d4rl_dict()
    fields["labels"] = np.array([2, 0, 1])
    np.testing.assert_array_equal(d4rl_io.from_d4rl_dict(fields).labels, [2, 0, 1])
    del fields["labels"]
    assert not d4rl_io.from_d4rl_dict(fields).has_labels


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda f: f.pop("actions"), "missing field 'actions'"),
        (lambda f: (f.pop("terminals"), f.pop("timeouts")), "'terminals' or 'timeouts'"),
        (lambda f: f.update(rewards=f["rewards"][:-1]), "field 'rewards' has 11 rows"),
        (lambda f: f.update(labels=np.zeros(5)), "field 'labels' has 5 entries"),
        (lambda f: f["labels"].__setitem__(1, 7), "'labels' changes inside an episode"),
        (lambda f: f["observations"].__setitem__((2, 1), np.nan), "observations: 1 rows hold NaN"),
        (lambda f: f.update(timeouts=np.full(12, 3)), "'timeouts' must hold booleans"),
    ],
)
def test_malformed_dicts_name_the_field(mutate, message):
    fields = d4rl_dict()
    mutate(fields)
    with pytest.raises(DataValidationError, match=message):
        d4rl_io.from_d4rl_dict(fields)


def test_file_errors_name_the_file(tmp_path):
    fields = d4rl_dict()
    del fields["actions"]
    path = tmp_path / "bad.npz"
    np.savez(path, **fields)
    with pytest.raises(DataValidationError, match=f"{path}: missing field 'actions'"):
        d4rl_io.read_d4rl_file(path)
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"garbage")
    with pytest.raises(MbbenchError, match="not a readable .npz"):
        d4rl_io.read_d4rl_file(corrupt)
    with pytest.raises(MbbenchError, match="no such file"):
        d4rl_io.read_d4rl_file(tmp_path / "missing.npz")
    csv = tmp_path / "x.csv"
    csv.write_text("a,b")
    with pytest.raises(MbbenchError, match="unknown format '.csv'"):
        d4rl_io.read_d4rl_file(csv)


def test_pickle_needs_explicit_trust(tmp_path):
    fields = d4rl_dict()
    npy = tmp_path / "paper.npy"
    np.save(npy, np.array(fields, dtype=object), allow_pickle=True)
    with pytest.raises(MbbenchError, match="--trust-pickle"):
        d4rl_io.read_d4rl_file(npy)
    with pytest.warns(UserWarning, match="unpickling"):
        data = d4rl_io.read_d4rl_file(npy, trust_pickle=True)
    assert data.n_episodes == 3
    pkl = tmp_path / "paper.pkl"
    pkl.write_bytes(pickle.dumps(fields))
    with pytest.raises(MbbenchError, match="--trust-pickle"):
        d4rl_io.read_d4rl_file(pkl)


def test_object_array_inside_npz_is_refused(tmp_path):
    path = tmp_path / "obj.npz"
    fields = d4rl_dict()
    fields["observations"] = np.array([object()] * 12, dtype=object)
    np.savez(path, **fields)
    with pytest.raises(MbbenchError, match="pickled object"):
        d4rl_io.read_d4rl_file(path)


def test_export_requires_npz_suffix(small_toy, tmp_path):
    with pytest.raises(MbbenchError, match="ending in .npz"):
        d4rl_io.write_npz(small_toy, tmp_path / "x.h5")
