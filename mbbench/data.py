"""`Trajectories`: the one in-memory dataset type of mbbench.

A whole dataset is held as flat columns (one row per transition) plus episode offsets, so that
every per-episode computation is a vectorised reduction over ``episode_starts`` rather than a
Python loop. Storage formats (Minari, D4RL-style npz) convert to and from this type and nothing
else.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np

from mbbench.errors import DataValidationError

FLOAT_COLUMNS = ("observations", "actions", "rewards", "next_observations")
FLAG_COLUMNS = ("terminations", "truncations")
#: Order in which arrays enter :meth:`Trajectories.sha256`. Changing it changes every hash.
CANONICAL_ORDER = FLOAT_COLUMNS + FLAG_COLUMNS + ("episode_starts", "labels")
UNKNOWN_LABEL = -1

_DTYPES = {
    **{name: np.dtype(np.float32) for name in FLOAT_COLUMNS},
    **{name: np.dtype(np.bool_) for name in FLAG_COLUMNS},
    "episode_starts": np.dtype(np.int64),
    "labels": np.dtype(np.int64),
}


class Episode(NamedTuple):
    """Views (no copies) of one episode's rows."""

    index: int
    label: int
    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_observations: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray


@dataclass(frozen=True, eq=False)
class Trajectories:
    """A multi-episode dataset as flat columns plus episode offsets.

    Episode ``e`` spans rows ``episode_starts[e]:episode_starts[e + 1]``; ``labels[e]`` is its
    ground-truth behaviour (an index into ``metadata["policies"]``), or -1 when unknown.
    Construction validates everything and never converts dtypes; use :meth:`from_arrays` to build
    one from arrays of other dtypes.
    """

    observations: np.ndarray  # [N, S] float32
    actions: np.ndarray  # [N, A] float32
    rewards: np.ndarray  # [N] float32
    next_observations: np.ndarray  # [N, S] float32
    terminations: np.ndarray  # [N] bool: the MDP ended at this step
    truncations: np.ndarray  # [N] bool: the episode was cut (time limit) at this step
    episode_starts: np.ndarray  # [E + 1] int64 offsets, 0 first and N last
    labels: np.ndarray  # [E] int64 behaviour labels, -1 = unknown
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _validate(self)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(
        cls,
        observations: Any,
        actions: Any,
        rewards: Any,
        next_observations: Any,
        terminations: Any,
        truncations: Any,
        episode_starts: Any,
        labels: Any = None,
        metadata: dict[str, Any] | None = None,
    ) -> Trajectories:
        """Build from array-likes, casting numeric columns to the canonical dtypes.

        Casting is explicit and checked: floats must be finite, flags must be boolean or 0/1,
        offsets and labels must be integral. ``labels=None`` means all unknown.
        """
        columns = {
            "observations": observations,
            "actions": actions,
            "rewards": rewards,
            "next_observations": next_observations,
            "terminations": terminations,
            "truncations": truncations,
            "episode_starts": episode_starts,
        }
        cast = {name: _cast(name, value) for name, value in columns.items()}
        n_episodes = max(len(cast["episode_starts"]) - 1, 0)
        if labels is None:
            cast["labels"] = np.full(n_episodes, UNKNOWN_LABEL, dtype=np.int64)
        else:
            cast["labels"] = _cast("labels", labels)
        return cls(**cast, metadata=dict(metadata or {}))

    # ------------------------------------------------------------------ sizes
    @property
    def n_transitions(self) -> int:
        return int(self.rewards.shape[0])

    @property
    def n_episodes(self) -> int:
        return int(self.episode_starts.shape[0] - 1)

    @property
    def obs_dim(self) -> int:
        return int(self.observations.shape[1])

    @property
    def act_dim(self) -> int:
        return int(self.actions.shape[1])

    @cached_property
    def episode_lengths(self) -> np.ndarray:
        """[E] number of transitions in each episode."""
        return np.diff(self.episode_starts)

    @cached_property
    def episode_index(self) -> np.ndarray:
        """[N] the episode each transition belongs to."""
        return np.repeat(np.arange(self.n_episodes), self.episode_lengths)

    @property
    def has_labels(self) -> bool:
        """True when every episode has a ground-truth label."""
        return bool(np.all(self.labels != UNKNOWN_LABEL))

    @property
    def n_behaviours(self) -> int:
        """Number of distinct known labels."""
        known = self.labels[self.labels != UNKNOWN_LABEL]
        return int(np.unique(known).size)

    # ------------------------------------------------------------------ reductions
    def episode_sum(self, values: np.ndarray) -> np.ndarray:
        """Per-episode sums of a per-transition array ([N, ...] -> [E, ...]), in float64."""
        return segment_sums(self._check_per_step(values), self.episode_starts)

    def episode_mean(self, values: np.ndarray) -> np.ndarray:
        """Per-episode means of a per-transition array ([N, ...] -> [E, ...]), in float64."""
        sums = self.episode_sum(values)
        lengths = self.episode_lengths.reshape((-1,) + (1,) * (sums.ndim - 1))
        return sums / lengths

    @property
    def episode_returns(self) -> np.ndarray:
        """[E] undiscounted return of each episode."""
        return self.episode_sum(self.rewards)

    def broadcast(self, per_episode: np.ndarray) -> np.ndarray:
        """Repeat a per-episode array ([E, ...]) to every transition ([N, ...])."""
        per_episode = _check_rows(per_episode, self.n_episodes, "per-episode", "episodes")
        return np.repeat(per_episode, self.episode_lengths, axis=0)

    def step_labels(self) -> np.ndarray:
        """[N] ground-truth label of each transition."""
        return self.broadcast(self.labels)

    # ------------------------------------------------------------------ subsets
    def select_episodes(self, which: np.ndarray | Sequence[int]) -> Trajectories:
        """A new dataset holding the chosen episodes, in the given order.

        ``which`` is a boolean mask over episodes or an array of episode indices.
        """
        index = self._episode_indices(which)
        if index.size == 0:
            raise DataValidationError("selection is empty: a dataset needs at least one episode")
        new_starts = np.zeros(index.size + 1, dtype=np.int64)
        np.cumsum(self.episode_lengths[index], out=new_starts[1:])
        rows = self.rows_of_episodes(index)
        return Trajectories(
            **{name: getattr(self, name)[rows] for name in FLOAT_COLUMNS + FLAG_COLUMNS},
            episode_starts=new_starts,
            labels=self.labels[index],
            metadata=dict(self.metadata),
        )

    def rows_of_episodes(self, episodes: np.ndarray) -> np.ndarray:
        """Row indices of the given episodes, concatenated in the given order."""
        lengths = self.episode_lengths[episodes]
        ends = np.cumsum(lengths)
        return np.repeat(self.episode_starts[episodes] - (ends - lengths), lengths) + np.arange(
            ends[-1] if ends.size else 0
        )

    @classmethod
    def concatenate(
        cls, parts: Sequence[Trajectories], metadata: dict | None = None
    ) -> Trajectories:
        """Join datasets end to end; metadata is the first part's unless given."""
        if not parts:
            raise DataValidationError("nothing to concatenate: no datasets given")
        offsets = np.cumsum([0] + [p.n_transitions for p in parts[:-1]])
        starts = np.concatenate(
            [p.episode_starts[:-1] + off for p, off in zip(parts, offsets, strict=True)]
            + [np.array([sum(p.n_transitions for p in parts)], dtype=np.int64)]
        )
        return cls(
            **{
                name: np.concatenate([getattr(p, name) for p in parts])
                for name in FLOAT_COLUMNS + FLAG_COLUMNS + ("labels",)
            },
            episode_starts=starts.astype(np.int64),
            metadata=dict(parts[0].metadata if metadata is None else metadata),
        )

    def with_labels(self, labels: np.ndarray) -> Trajectories:
        """The same data with other episode labels."""
        return replace(self, labels=_cast("labels", labels))

    def with_metadata(self, **updates: Any) -> Trajectories:
        """The same data with metadata keys added or replaced."""
        return replace(self, metadata={**self.metadata, **updates})

    def iter_episodes(self) -> Iterator[Episode]:
        """Yield each episode as views into the flat columns (a loop over episodes, not steps)."""
        for e in range(self.n_episodes):
            lo, hi = int(self.episode_starts[e]), int(self.episode_starts[e + 1])
            yield Episode(
                e,
                int(self.labels[e]),
                *(getattr(self, name)[lo:hi] for name in FLOAT_COLUMNS + FLAG_COLUMNS),
            )

    # ------------------------------------------------------------------ identity
    def sha256(self) -> str:
        """Hash of the arrays (not the metadata), in :data:`CANONICAL_ORDER`.

        Each array contributes its name, little-endian dtype string and shape, then its bytes in
        C order and little-endian byte order, so the hash is the same on every platform. The
        arrays are treated as immutable, so the hash is computed once and cached.
        """
        cached = self.__dict__.get("_sha256")
        if cached is not None:
            return cached
        digest = hashlib.sha256()
        for name in CANONICAL_ORDER:
            array = getattr(self, name)
            little = array.dtype.newbyteorder("<")
            header = f"{name}|{little.str}|{','.join(map(str, array.shape))}\n"
            digest.update(header.encode())
            digest.update(memoryview(np.ascontiguousarray(array, dtype=little)).cast("B"))
        self.__dict__["_sha256"] = digest.hexdigest()
        return self.__dict__["_sha256"]

    def summary(self) -> dict[str, Any]:
        """Sizes, label counts and each label's mean episode return, for `mbbench info`."""
        is_known = self.labels != UNKNOWN_LABEL
        values, inverse, counts = np.unique(self.labels[is_known], return_inverse=True,
                                            return_counts=True)
        returns = np.bincount(inverse, weights=self.episode_returns[is_known]) / counts
        return {
            "episodes": self.n_episodes,
            "transitions": self.n_transitions,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "episode_length_min": int(self.episode_lengths.min()),
            "episode_length_max": int(self.episode_lengths.max()),
            "labels_present": self.has_labels,
            "episodes_per_label": {int(v): int(c) for v, c in zip(values, counts, strict=True)},
            "mean_return_per_label": {int(v): float(r)
                                      for v, r in zip(values, returns, strict=True)},
        }

    # ------------------------------------------------------------------ helpers
    def _check_per_step(self, values: np.ndarray) -> np.ndarray:
        return _check_rows(values, self.n_transitions, "per-transition", "transitions")

    def _episode_indices(self, which: np.ndarray | Sequence[int]) -> np.ndarray:
        which = np.asarray(which)
        if which.dtype == np.bool_:
            if which.shape != (self.n_episodes,):
                raise DataValidationError(
                    f"episode mask has shape {which.shape}, expected ({self.n_episodes},)"
                )
            return np.flatnonzero(which)
        if which.size and not np.issubdtype(which.dtype, np.integer):
            raise DataValidationError(f"episode indices must be integers, got {which.dtype}")
        index = which.astype(np.int64).reshape(-1)
        if index.size and (index.min() < 0 or index.max() >= self.n_episodes):
            raise DataValidationError(
                f"episode index out of range [0, {self.n_episodes}): "
                f"min {index.min()}, max {index.max()}"
            )
        return index


def _check_rows(values: np.ndarray, expected: int, kind: str, unit: str) -> np.ndarray:
    values = np.asarray(values)
    if values.shape[0] != expected:
        raise DataValidationError(
            f"{kind} array has {values.shape[0]} rows, dataset has {expected} {unit}"
        )
    return values


def segment_sums(values: np.ndarray, starts: np.ndarray, block_rows: int = 4096) -> np.ndarray:
    """Float64 sums of ``values`` over the segments ``starts[i]:starts[i + 1]``.

    Equivalent to ``np.add.reduceat(values, starts[:-1], axis=0, dtype=np.float64)`` but done in
    row blocks that fit in cache: casting a whole float32 column to float64 first, or letting
    reduceat cast element by element, is 3x slower on a 1M x 100 array.
    """
    n = values.shape[0]
    out = np.zeros((starts.size - 1,) + values.shape[1:], dtype=np.float64)
    for lo in range(0, n, block_rows):
        hi = min(lo + block_rows, n)
        first = int(np.searchsorted(starts, lo, side="right")) - 1
        inner = starts[first + 1 : int(np.searchsorted(starts, hi, side="left"))]
        local = np.concatenate([[0], inner - lo])
        out[first : first + local.size] += np.add.reduceat(
            values[lo:hi], local, axis=0, dtype=np.float64
        )
    return out


def episode_starts_from_ends(ends: np.ndarray) -> np.ndarray:
    """Offsets ``[E + 1]`` from a boolean per-step "episode ends here" array.

    A trailing partial episode (no end flag on the last row) is kept as its own episode.
    """
    ends = np.asarray(ends, dtype=bool)
    cut = np.flatnonzero(ends) + 1
    if cut.size == 0 or cut[-1] != ends.size:
        cut = np.append(cut, ends.size)
    return np.concatenate([[0], cut]).astype(np.int64)


# ---------------------------------------------------------------------- validation
def _cast(name: str, value: Any) -> np.ndarray:
    array = np.asarray(value)
    target = _DTYPES[name]
    if array.dtype == object or array.dtype.kind in "USV":
        raise DataValidationError(f"{name}: expected numbers, got dtype {array.dtype}")
    if target.kind == "b":
        if array.dtype.kind != "b":
            if not np.all((array == 0) | (array == 1)):
                raise DataValidationError(f"{name}: flags must be boolean or 0/1")
        return array.astype(np.bool_)
    if target.kind == "i":
        if array.dtype.kind == "f":
            if not np.all(np.isfinite(array)) or not np.all(array == np.round(array)):
                raise DataValidationError(f"{name}: expected integers, got non-integral values")
        elif array.dtype.kind not in "iub":
            raise DataValidationError(f"{name}: expected integers, got dtype {array.dtype}")
        return array.astype(np.int64)
    if array.dtype.kind not in "fiub":
        raise DataValidationError(f"{name}: expected floats, got dtype {array.dtype}")
    return array.astype(np.float32)


def _validate(data: Trajectories) -> None:
    for name, dtype in _DTYPES.items():
        value = getattr(data, name)
        if not isinstance(value, np.ndarray):
            raise DataValidationError(
                f"{name}: expected a numpy array, got {type(value).__name__}"
            )
        if value.dtype != dtype:
            raise DataValidationError(
                f"{name}: expected dtype {dtype}, got {value.dtype} "
                "(use Trajectories.from_arrays to cast)"
            )
    for name, ndim in [("observations", 2), ("actions", 2), ("next_observations", 2)]:
        if getattr(data, name).ndim != ndim:
            raise DataValidationError(
                f"{name}: expected a 2-d array [N, dim], got shape {getattr(data, name).shape}"
            )
    for name in ("rewards", "terminations", "truncations", "episode_starts", "labels"):
        if getattr(data, name).ndim != 1:
            raise DataValidationError(
                f"{name}: expected a 1-d array, got shape {getattr(data, name).shape}"
            )
    n = data.observations.shape[0]
    if n == 0:
        raise DataValidationError("observations: the dataset has no transitions")
    for name in FLOAT_COLUMNS + FLAG_COLUMNS:
        if getattr(data, name).shape[0] != n:
            raise DataValidationError(
                f"{name}: has {getattr(data, name).shape[0]} rows but observations has {n}"
            )
    if data.next_observations.shape != data.observations.shape:
        raise DataValidationError(
            f"next_observations: shape {data.next_observations.shape} differs from "
            f"observations {data.observations.shape}"
        )
    for name in FLOAT_COLUMNS:
        finite = np.isfinite(getattr(data, name))
        if not finite.all():
            rows = np.flatnonzero(~finite.reshape(n, -1).all(axis=1))
            raise DataValidationError(
                f"{name}: {rows.size} rows hold NaN or inf (first at row {rows[0]})"
            )
    starts = data.episode_starts
    if starts.size < 2:
        raise DataValidationError("episode_starts: needs at least two offsets (one episode)")
    if starts[0] != 0 or starts[-1] != n:
        raise DataValidationError(
            f"episode_starts: must run from 0 to N={n}, got {starts[0]} to {starts[-1]}"
        )
    steps = np.diff(starts)
    if np.any(steps <= 0):
        bad = int(np.flatnonzero(steps <= 0)[0])
        raise DataValidationError(
            f"episode_starts: offsets must strictly increase (episode {bad} is empty or negative)"
        )
    n_episodes = starts.size - 1
    if data.labels.shape[0] != n_episodes:
        raise DataValidationError(
            f"labels: has {data.labels.shape[0]} entries but there are {n_episodes} episodes"
        )
    if data.labels.size and data.labels.min() < UNKNOWN_LABEL:
        raise DataValidationError("labels: must be >= 0, or -1 for unknown")
    ends = data.terminations | data.truncations
    last = np.zeros(n, dtype=bool)
    last[starts[1:] - 1] = True
    if np.any(ends & ~last):
        row = int(np.flatnonzero(ends & ~last)[0])
        raise DataValidationError(
            f"terminations/truncations: row {row} ends an episode but is not the last row of "
            "its episode in episode_starts"
        )
    if not isinstance(data.metadata, dict):
        raise DataValidationError(f"metadata: expected a dict, got {type(data.metadata).__name__}")
