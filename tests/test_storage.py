import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from mbbench import storage
from mbbench.data import Trajectories
from mbbench.errors import DataValidationError, MbbenchError

ID = "mbbench/toy/test-mixed-v0"


def test_minari_round_trip_is_identical(small_toy):
    storage.save_dataset(small_toy, ID)
    back = storage.load_dataset(ID, verify=True)
    for name in ("observations", "actions", "rewards", "next_observations", "terminations",
                 "truncations", "episode_starts", "labels"):
        np.testing.assert_array_equal(getattr(back, name), getattr(small_toy, name), err_msg=name)
    assert back.sha256() == small_toy.sha256()
    assert back.metadata["policies"] == small_toy.metadata["policies"]
    assert back.metadata["id"] == ID


def test_episode_metadata_holds_label_and_policy_id(small_toy):
    import minari

    storage.save_dataset(small_toy, ID)
    dataset = minari.load_dataset(ID)
    assert dataset.total_episodes == small_toy.n_episodes
    meta = list(dataset.storage.get_episode_metadata(range(dataset.total_episodes)))
    assert [m["label"] for m in meta] == small_toy.labels.tolist()
    assert meta[0]["policy_id"] == f"toy-b{small_toy.labels[0]}"
    first = next(iter(dataset.iterate_episodes()))
    assert len(first.observations) == small_toy.episode_lengths[0] + 1


def test_honours_minari_datasets_path(small_toy, datasets_root):
    path = storage.save_dataset(small_toy, ID)
    assert path == datasets_root / ID
    assert storage.list_datasets() == [ID]
    summary = storage.read_summary(ID)
    assert summary["episodes"] == small_toy.n_episodes
    assert summary["sha256"] == small_toy.sha256()
    assert summary["labels_present"] is True


def test_refuses_to_overwrite_unless_asked(small_toy):
    storage.save_dataset(small_toy, ID)
    with pytest.raises(MbbenchError, match="already exists"):
        storage.save_dataset(small_toy, ID)
    relabelled = small_toy.with_labels(np.zeros(small_toy.n_episodes, dtype=np.int64))
    storage.save_dataset(relabelled, ID, overwrite=True)
    assert storage.load_dataset(ID).labels.max() == 0


def test_failed_write_leaves_old_dataset_and_no_staging(small_toy, datasets_root, monkeypatch):
    storage.save_dataset(small_toy, ID)
    before = storage.load_dataset(ID).sha256()

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(storage, "_ensure_namespaces", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        storage.save_dataset(small_toy.with_labels(np.zeros(small_toy.n_episodes, dtype=np.int64)),
                             ID, overwrite=True)
    assert storage.load_dataset(ID).sha256() == before
    assert not [p for p in datasets_root.iterdir() if p.name.startswith(".staging")]


def test_killed_writer_leaves_nothing_that_reads_as_complete(datasets_root):
    """SIGKILL a process in the middle of writing a large dataset."""
    script = textwrap.dedent(f"""
        import os
        os.environ["MINARI_DATASETS_PATH"] = {str(datasets_root)!r}
        from mbbench import storage
        from mbbench.generate.toy import ToyConfig, make_toy_dataset
        data = make_toy_dataset(ToyConfig(episodes_per_behaviour=1500, min_length=5,
                                          max_length=10))
        print("writing", flush=True)
        storage.save_dataset(data, {ID!r})
        print("done", flush=True)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    deadline = time.time() + 60
    while time.time() < deadline and not any(datasets_root.glob(".staging-*/**/*.hdf5")):
        time.sleep(0.01)
    proc.kill()
    proc.wait()
    assert storage.list_datasets() == []
    assert not storage.exists(ID)
    with pytest.raises(MbbenchError, match="not found"):
        storage.load_dataset(ID)


def test_verify_detects_tampering(small_toy, datasets_root):
    import h5py

    storage.save_dataset(small_toy, ID)
    with h5py.File(datasets_root / ID / "data" / "main_data.hdf5", "a") as f:
        f["episode_0"]["rewards"][0] += 1.0
    with pytest.raises(MbbenchError, match="sha256 mismatch"):
        storage.load_dataset(ID, verify=True)


def test_corrupt_file_gives_clear_error(small_toy, datasets_root):
    storage.save_dataset(small_toy, ID)
    (datasets_root / ID / "data" / "main_data.hdf5").write_bytes(b"not hdf5 at all")
    with pytest.raises(MbbenchError, match=f"dataset {ID}: cannot read"):
        storage.load_dataset(ID)


def test_inconsistent_next_observations_are_refused(small_toy):
    arrays = {name: getattr(small_toy, name).copy() for name in (
        "observations", "actions", "rewards", "next_observations", "terminations",
        "truncations", "episode_starts", "labels")}
    arrays["next_observations"][0] += 1.0
    with pytest.raises(DataValidationError, match="next_observations: row 0 \\(episode 0\\)"):
        storage.save_dataset(Trajectories(**arrays), ID)
    assert storage.list_datasets() == []


@pytest.mark.parametrize("bad_id", ["noversion", "a/b", "a/b-vx", "/a-v0", "a/.hidden-v0"])
def test_invalid_ids(small_toy, bad_id):
    with pytest.raises(MbbenchError, match="invalid dataset id"):
        storage.save_dataset(small_toy, bad_id)
