"""Import and export of D4RL-style flat dicts (``.npz``), so users can cluster their own data.

Fields (one row per transition unless noted):

====================  ========  ===========================================================
field                 required  meaning
====================  ========  ===========================================================
observations          yes       [N, S]
actions               yes       [N, A]
rewards               yes       [N]
terminals             one of    [N] the MDP ended at this step
timeouts              these     [N] the episode was cut at this step
next_observations     no        [N, S]; derived from ``observations`` when absent
labels                no        [N] per step (constant inside an episode) or [E] per episode
episode_starts        no        [E + 1] offsets; otherwise episodes end at terminals|timeouts
metadata_json         no        a JSON string of dataset metadata (written by export)
====================  ========  ===========================================================

When ``next_observations`` is absent it is the next row's observation inside an episode and,
on an episode's last step, a copy of that step's own observation (the true final state is not
in a D4RL dict); ``metadata["next_observations"]`` then says ``"derived"``.

The paper's released ``.npy`` files hold a pickled dict. Unpickling runs arbitrary code, so
they are read only with ``trust_pickle=True`` (CLI: ``--trust-pickle``), with a warning.
"""

from __future__ import annotations

import json
import os
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mbbench.atomic import atomic_path
from mbbench.data import Trajectories, episode_starts_from_ends
from mbbench.errors import DataValidationError, MbbenchError

REQUIRED = ("observations", "actions", "rewards")
KNOWN = REQUIRED + (
    "terminals", "timeouts", "next_observations", "labels", "episode_starts", "metadata_json",
)


def read_d4rl_file(path: str | os.PathLike, trust_pickle: bool = False) -> Trajectories:
    """Read a ``.npz`` (or, with ``trust_pickle``, a pickled ``.npy``/``.pkl`` dict)."""
    path = Path(path)
    if not path.is_file():
        raise MbbenchError(f"{path}: no such file")
    fields = _read_fields(path, trust_pickle)
    try:
        return from_d4rl_dict(fields)
    except DataValidationError as exc:
        raise DataValidationError(f"{path}: {exc}") from exc


def from_d4rl_dict(fields: Mapping[str, Any]) -> Trajectories:
    """Build :class:`Trajectories` from a D4RL-style dict of arrays (see module docstring)."""
    missing = [name for name in REQUIRED if name not in fields]
    if missing:
        raise DataValidationError(f"missing field {missing[0]!r} (required: {', '.join(REQUIRED)})")
    if "terminals" not in fields and "timeouts" not in fields:
        raise DataValidationError("missing field 'terminals' or 'timeouts': episode ends unknown")
    arrays = {name: np.asarray(fields[name]) for name in KNOWN if name in fields}
    n = arrays["observations"].shape[0] if arrays["observations"].ndim else 0
    for name in ("actions", "rewards", "terminals", "timeouts", "next_observations"):
        if name in arrays and (arrays[name].ndim == 0 or arrays[name].shape[0] != n):
            rows = arrays[name].shape[0] if arrays[name].ndim else 0
            raise DataValidationError(f"field {name!r} has {rows} rows, 'observations' has {n}")
    zeros = np.zeros(n, dtype=bool)
    terminals = _flags(arrays, "terminals", zeros)
    timeouts = _flags(arrays, "timeouts", zeros)
    if "episode_starts" in arrays:
        starts = arrays["episode_starts"]
    else:
        starts = episode_starts_from_ends(terminals | timeouts)
    observations = arrays["observations"]
    metadata = _metadata(arrays)
    if "next_observations" in arrays:
        next_observations = arrays["next_observations"]
    else:
        next_observations = _derive_next_observations(observations, np.asarray(starts))
        metadata["next_observations"] = "derived"
    labels = _episode_labels(arrays.get("labels"), np.asarray(starts), n)
    return Trajectories.from_arrays(
        observations, arrays["actions"], arrays["rewards"], next_observations,
        terminals, timeouts, starts, labels, metadata,
    )


def to_d4rl_dict(data: Trajectories) -> dict[str, np.ndarray]:
    """The D4RL-style dict of ``data``, with per-step labels and exact episode offsets."""
    return {
        "observations": data.observations,
        "actions": data.actions,
        "rewards": data.rewards,
        "next_observations": data.next_observations,
        "terminals": data.terminations,
        "timeouts": data.truncations,
        "labels": data.step_labels(),
        "episode_starts": data.episode_starts,
        "metadata_json": np.array(json.dumps(data.metadata)),
    }


def write_npz(data: Trajectories, path: str | os.PathLike) -> Path:
    """Write ``data`` to a compressed ``.npz`` atomically."""
    path = Path(path)
    if path.suffix != ".npz":
        raise MbbenchError(f"{path}: export writes .npz files; give a path ending in .npz")
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **to_d4rl_dict(data))
    return path


# ---------------------------------------------------------------------- internals
def _read_fields(path: Path, trust_pickle: bool) -> Mapping[str, Any]:
    if path.suffix == ".npz":
        if not zipfile.is_zipfile(path):
            raise MbbenchError(f"{path}: not a readable .npz archive (not a zip file)")
        try:
            with np.load(path, allow_pickle=False) as archive:
                return {name: archive[name] for name in archive.files}
        except ValueError as exc:
            if "pickle" in str(exc).lower():
                raise MbbenchError(
                    f"{path}: an array in this archive is a pickled object; "
                    "pass --trust-pickle only if you trust its source"
                ) from exc
            raise MbbenchError(f"{path}: not a readable .npz archive ({exc})") from exc
        except Exception as exc:  # zipfile.BadZipFile, OSError, EOFError
            raise MbbenchError(f"{path}: not a readable .npz archive ({exc})") from exc
    if path.suffix in (".npy", ".pkl", ".pickle"):
        if not trust_pickle:
            raise MbbenchError(
                f"{path}: this format holds a pickled object, and unpickling can run arbitrary "
                "code; pass --trust-pickle (trust_pickle=True) only if you trust its source"
            )
        warnings.warn(f"unpickling {path} because trust_pickle was given", stacklevel=3)
        return _read_pickled(path)
    raise MbbenchError(f"{path}: unknown format {path.suffix!r}; expected .npz (or .npy/.pkl)")


def _read_pickled(path: Path) -> Mapping[str, Any]:
    try:
        if path.suffix == ".npy":
            obj = np.load(path, allow_pickle=True)
            obj = obj.item() if obj.dtype == object and obj.shape == () else obj
        else:
            import pickle

            with open(path, "rb") as handle:
                obj = pickle.load(handle)
    except Exception as exc:
        raise MbbenchError(f"{path}: cannot read pickled data ({exc})") from exc
    if not isinstance(obj, Mapping):
        raise MbbenchError(f"{path}: expected a dict of arrays, found {type(obj).__name__}")
    return obj


def _flags(arrays: dict[str, np.ndarray], name: str, default: np.ndarray) -> np.ndarray:
    if name not in arrays:
        return default
    values = arrays[name].reshape(-1)
    if values.dtype.kind not in "biuf" or not np.all((values == 0) | (values == 1)):
        raise DataValidationError(f"field {name!r} must hold booleans or 0/1")
    return values.astype(bool)


def _metadata(arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    if "metadata_json" not in arrays:
        return {}
    try:
        meta = json.loads(str(arrays["metadata_json"]))
    except json.JSONDecodeError as exc:
        raise DataValidationError(f"field 'metadata_json' is not valid JSON ({exc})") from exc
    if not isinstance(meta, dict):
        raise DataValidationError("field 'metadata_json' must hold a JSON object")
    return meta


def _derive_next_observations(observations: np.ndarray, starts: np.ndarray) -> np.ndarray:
    if observations.ndim != 2 or starts.ndim != 1 or starts.size < 2:
        return observations  # Trajectories' validation reports the shape problem
    next_obs = np.empty_like(observations)
    next_obs[:-1] = observations[1:]
    last = np.clip(starts[1:] - 1, 0, max(observations.shape[0] - 1, 0))
    next_obs[last] = observations[last]
    return next_obs


def _episode_labels(labels: np.ndarray | None, starts: np.ndarray, n: int) -> np.ndarray | None:
    if labels is None:
        return None
    labels = labels.reshape(-1)
    n_episodes = starts.size - 1
    valid_starts = starts.size >= 2 and starts[0] == 0 and starts[-1] == n and np.all(
        np.diff(starts) > 0
    )
    if labels.size == n_episodes or not valid_starts:
        return labels  # invalid offsets are reported by Trajectories' validation
    if labels.size != n:
        raise DataValidationError(
            f"field 'labels' has {labels.size} entries; expected {n} (per step) or "
            f"{n_episodes} (per episode)"
        )
    first = labels[starts[:-1]]
    if np.any(np.repeat(first, np.diff(starts)) != labels):
        raise DataValidationError("field 'labels' changes inside an episode")
    return first
