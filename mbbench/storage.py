"""Minari (HDF5) storage of :class:`Trajectories`.

Layout follows Minari 0.5: ``<root>/<namespace>/<name>-vN/data/`` with ``root`` =
``MINARI_DATASETS_PATH`` (default ``~/.minari/datasets``). Each episode stores T+1 observations
(its ``observations`` rows plus the last ``next_observations`` row), and in its episode metadata
the behaviour ``label`` and ``policy_id``. Dataset metadata holds mbbench's own metadata (task,
preset, variant, behaviour-policy table, provenance) as JSON under ``mbbench`` and the array
hash under ``mbbench_sha256``.

Writes are atomic: a dataset is built in a hidden staging folder under the root (invisible to
Minari's listing) and renamed into place only once complete.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import threading
import uuid
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from mbbench.atomic import replace_directory, write_json_atomic
from mbbench.data import Trajectories
from mbbench.errors import DataValidationError, MbbenchError
from mbbench.tasks import TASKS

_ENV_LOCK = threading.Lock()
NAMESPACE_FILE = "namespace_metadata.json"


def datasets_root() -> Path:
    """The Minari datasets root, honouring ``MINARI_DATASETS_PATH``."""
    root = os.environ.get("MINARI_DATASETS_PATH")
    return Path(root) if root else Path.home() / ".minari" / "datasets"


def dataset_path(dataset_id: str) -> Path:
    return datasets_root() / dataset_id


def exists(dataset_id: str) -> bool:
    return (dataset_path(dataset_id) / "data").is_dir()


def save_dataset(
    data: Trajectories,
    dataset_id: str,
    *,
    overwrite: bool = False,
    description: str | None = None,
) -> Path:
    """Write ``data`` as Minari dataset ``dataset_id`` and return its folder.

    Raises if the id exists unless ``overwrite``; either way the old dataset stays readable until
    the new one is completely written.
    """
    _check_id(dataset_id)
    _check_consecutive_observations(data)
    target = dataset_path(dataset_id)
    if (target / "data").exists() and not overwrite:
        raise MbbenchError(f"dataset {dataset_id} already exists at {target}; pass overwrite")
    root = datasets_root()
    staging = root / f".staging-{uuid.uuid4().hex}"
    try:
        with _minari_root(staging):
            _create_with_minari(data, dataset_id, description)
        _ensure_namespaces(root, dataset_id)
        replace_directory(staging / dataset_id, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target


def load_dataset(dataset_id: str, verify: bool = False) -> Trajectories:
    """Read Minari dataset ``dataset_id`` into :class:`Trajectories`.

    With ``verify`` the arrays' sha256 is recomputed and compared with the stored one.
    """
    import minari  # deferred: minari imports take ~1 s

    path = dataset_path(dataset_id)
    if not (path / "data").is_dir():
        raise MbbenchError(f"dataset {dataset_id} not found under {datasets_root()}")
    try:
        storage = minari.dataset.minari_storage.MinariStorage.read(path / "data")
        meta = storage.metadata
        n_episodes = storage.total_episodes
        episodes = list(storage.get_episodes(range(n_episodes)))
        episode_meta = list(storage.get_episode_metadata(range(n_episodes)))
    except MbbenchError:
        raise
    except Exception as exc:  # h5py/JSON errors from a corrupt or foreign file
        raise MbbenchError(f"dataset {dataset_id}: cannot read {path}: {exc}") from exc
    if n_episodes == 0:
        raise MbbenchError(f"dataset {dataset_id}: holds no episodes")
    data = _from_episodes(dataset_id, episodes, episode_meta, meta)
    if verify:
        stored = meta.get("mbbench_sha256")
        actual = data.sha256()
        if stored != actual:
            raise MbbenchError(
                f"dataset {dataset_id}: sha256 mismatch (stored {stored}, computed {actual})"
            )
    return data


def read_summary(dataset_id: str) -> dict[str, Any]:
    """Metadata of a stored dataset without loading its arrays."""
    import minari

    path = dataset_path(dataset_id) / "data"
    raw = minari.dataset.minari_storage.MinariStorage.read_raw_metadata(path)
    meta = json.loads(raw.get("mbbench", "{}"))
    return {
        "id": dataset_id,
        "episodes": int(raw.get("total_episodes", 0)),
        "steps": int(raw.get("total_steps", 0)),
        "labels_present": bool(meta.get("labels_present", False)),
        "sha256": raw.get("mbbench_sha256", ""),
        "task": meta.get("task"),
        "preset": meta.get("preset"),
        "variant": meta.get("variant"),
    }


def list_datasets(prefix: str = "") -> list[str]:
    """Ids of complete local datasets (those with a ``data`` folder), sorted."""
    root = datasets_root()
    if not root.is_dir():
        return []
    ids = [
        data_dir.parent.relative_to(root).as_posix()
        for data_dir in root.rglob("data")
        if data_dir.is_dir() and not any(part.startswith(".") for part in
                                         data_dir.relative_to(root).parts)
    ]
    return sorted(i for i in ids if i.startswith(prefix))


def delete_dataset(dataset_id: str) -> None:
    path = dataset_path(dataset_id)
    if not path.exists():
        raise MbbenchError(f"dataset {dataset_id} not found under {datasets_root()}")
    shutil.rmtree(path)


# ---------------------------------------------------------------------- internals
def _check_id(dataset_id: str) -> None:
    parts = dataset_id.split("/")
    if len(parts) < 2 or not parts[-1].rsplit("-v", 1)[-1].isdigit() or any(
        not p or p.startswith(".") for p in parts
    ):
        raise MbbenchError(
            f"invalid dataset id {dataset_id!r}: expected <namespace>/<name>-v<N>, "
            "e.g. mbbench/hopper/standard-mixed-v0"
        )


def _check_consecutive_observations(data: Trajectories) -> None:
    """Minari stores T+1 observations per episode, so next_obs[t] must equal obs[t+1]."""
    inner = np.ones(data.n_transitions, dtype=bool)
    inner[data.episode_starts[1:] - 1] = False
    rows = np.flatnonzero(inner)
    mismatch = np.any(data.next_observations[rows] != data.observations[rows + 1], axis=1)
    if mismatch.any():
        row = int(rows[np.flatnonzero(mismatch)[0]])
        episode = int(np.searchsorted(data.episode_starts, row, side="right") - 1)
        raise DataValidationError(
            f"next_observations: row {row} (episode {episode}) differs from the next row's "
            "observation; Minari stores each episode as one observation sequence. Drop "
            "next_observations from the input to derive it, or keep the data as .npz"
        )


@contextlib.contextmanager
def _minari_root(root: Path) -> Iterator[None]:
    """Point Minari at ``root`` for the duration (Minari reads the variable on every call)."""
    with _ENV_LOCK:
        old = os.environ.get("MINARI_DATASETS_PATH")
        os.environ["MINARI_DATASETS_PATH"] = str(root)
        try:
            yield
        finally:
            if old is None:
                del os.environ["MINARI_DATASETS_PATH"]
            else:
                os.environ["MINARI_DATASETS_PATH"] = old


def _spaces(data: Trajectories) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """Unbounded boxes: noisy variants leave the env's action bounds, so no bound is claimed."""
    obs = gym.spaces.Box(-np.inf, np.inf, shape=(data.obs_dim,), dtype=np.float32)
    act = gym.spaces.Box(-np.inf, np.inf, shape=(data.act_dim,), dtype=np.float32)
    return obs, act


def _create_with_minari(data: Trajectories, dataset_id: str, description: str | None) -> None:
    import minari
    from minari.data_collector import EpisodeBuffer

    observation_space, action_space = _spaces(data)
    starts = data.episode_starts
    buffers = []
    for e in range(data.n_episodes):
        lo, hi = int(starts[e]), int(starts[e + 1])
        buffers.append(
            EpisodeBuffer(
                id=e,
                observations=np.concatenate(
                    [data.observations[lo:hi], data.next_observations[hi - 1: hi]]
                ),
                actions=data.actions[lo:hi],
                rewards=data.rewards[lo:hi],
                terminations=data.terminations[lo:hi],
                truncations=data.truncations[lo:hi],
            )
        )
    meta = data.metadata
    with warnings.catch_warnings():
        # Minari nags about optional fields (author, permalink, eval env) we deliberately leave out.
        warnings.filterwarnings("ignore", category=UserWarning, module=r"minari\..*")
        dataset = minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            observation_space=observation_space,
            action_space=action_space,
            # What made the data (e.g. "SB3 PPO, 6 behaviour policies, N(0, 0.2) exploration
            # noise"), as the generator records it; no author or permalink is invented.
            algorithm_name=meta.get("algorithm"),
            description=description or f"mbbench dataset {dataset_id}",
            data_format="hdf5",
            **_env_and_reference_scores(meta),
        )
    policies = meta.get("policies", [])
    episode_meta = [
        {"label": int(label), "policy_id": _policy_id(policies, int(label))}
        for label in data.labels
    ]
    dataset.storage.update_episode_metadata(episode_meta, range(data.n_episodes))
    try:
        stored_meta = json.dumps({**meta, "labels_present": data.has_labels})
    except TypeError as exc:
        raise MbbenchError(f"metadata of {dataset_id} is not JSON-serialisable: {exc}") from exc
    dataset.storage.update_metadata({"mbbench": stored_meta, "mbbench_sha256": data.sha256()})


def _env_and_reference_scores(meta: dict) -> dict[str, Any]:
    """The env spec and D4RL-style reference scores, where the env is registered in Gymnasium.

    Minari keeps reference scores only together with an env spec, so both or neither are passed.
    """
    env_id = meta.get("env_id")
    if not env_id or env_id not in gym.registry:
        return {}
    kwargs: dict[str, Any] = {"env": gym.spec(env_id)}
    task = TASKS.get(str(meta.get("task", "")))
    if task is not None and task.ref_expert is not None:
        kwargs.update(ref_min_score=task.ref_random, ref_max_score=task.ref_expert)
    return kwargs


def _policy_id(policies: list[dict], label: int) -> str:
    if 0 <= label < len(policies):
        return str(policies[label].get("policy_id", label))
    return "" if label < 0 else str(label)


def _ensure_namespaces(root: Path, dataset_id: str) -> None:
    """Give every namespace folder above the dataset its (empty) Minari metadata file."""
    parts = dataset_id.split("/")[:-1]
    for depth in range(1, len(parts) + 1):
        meta_file = root.joinpath(*parts[:depth]) / NAMESPACE_FILE
        if not meta_file.exists():
            write_json_atomic(meta_file, {})


def _from_episodes(
    dataset_id: str, episodes: list[dict], episode_meta: list[dict], raw_meta: dict
) -> Trajectories:
    lengths = np.array([len(ep["rewards"]) for ep in episodes], dtype=np.int64)
    for ep, n in zip(episodes, lengths, strict=True):
        if len(ep["observations"]) != n + 1 or len(ep["actions"]) != n:
            raise MbbenchError(
                f"dataset {dataset_id}: episode {ep['id']} has {len(ep['observations'])} "
                f"observations and {len(ep['actions'])} actions for {n} rewards"
            )
    observations = np.concatenate([ep["observations"][:-1] for ep in episodes])
    next_observations = np.concatenate([ep["observations"][1:] for ep in episodes])
    starts = np.concatenate([[0], np.cumsum(lengths)])
    labels = np.array([int(m.get("label", -1)) for m in episode_meta], dtype=np.int64)
    try:
        metadata = json.loads(raw_meta.get("mbbench", "{}"))
    except json.JSONDecodeError as exc:
        raise MbbenchError(f"dataset {dataset_id}: metadata field 'mbbench' is not JSON") from exc
    metadata.pop("labels_present", None)
    metadata["id"] = dataset_id
    try:
        return Trajectories.from_arrays(
            observations,
            np.concatenate([ep["actions"] for ep in episodes]),
            np.concatenate([ep["rewards"] for ep in episodes]),
            next_observations,
            np.concatenate([ep["terminations"] for ep in episodes]),
            np.concatenate([ep["truncations"] for ep in episodes]),
            starts,
            labels,
            metadata,
        )
    except DataValidationError as exc:
        raise DataValidationError(f"dataset {dataset_id}: {exc}") from exc
