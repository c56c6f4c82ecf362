"""A dataset's fingerprint, and whether two builds of one recipe are the same dataset.

The same zoo and recipe give other bytes on a CPU whose kernels differ (the rollouts amplify
last-bit differences), so bytes alone cannot say whether a rebuild is the benchmark's dataset.
Its fingerprint can: per behaviour label, the episode count, the length and return
distributions (mean, std, quartiles) and the per-dimension mean and std of states and actions,
each with its standard error (a seeded bootstrap over the label's episodes), and the tier
check. Two builds are **equivalent** when they have the same labels and episode counts, the
same tier verdict, and every statistic agrees within ``tolerance`` standard errors:
``|a - b| / sqrt(se_a^2 + se_b^2)``.

The tolerance is measured, not chosen (:func:`measure_tolerance`): split each label's
episodes of one build at random into two halves, two collections of the same recipe that
differ only in their rollout seeds, and take the largest z over all statistics and over many
splits. z is scale-free, so the halves' spread is the spread of two full builds. The measured
values are in ``zoo/fingerprint-tolerances.json`` per task.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mbbench.atomic import read_json, write_json_atomic
from mbbench.data import Trajectories
from mbbench.errors import MbbenchError

FORMAT = 1
#: Bootstrap resamples behind every standard error.
BOOTSTRAP = 200
#: Fewest episodes of a label whose statistics are judged. A bootstrap over fewer is no
#: estimate of a standard error (three episodes that share a value give an error of 0), so a
#: smaller label is judged by its episode count alone.
MIN_JUDGED = 10
_SEED = 20_240_717  # fixed: a fingerprint is a function of the bytes alone
_QUARTILES = (0.25, 0.5, 0.75)
TOLERANCES_FILE = Path(__file__).resolve().parents[2] / "zoo" / "fingerprint-tolerances.json"
TOLERANCES_FORMAT = "mbbench-fingerprint-tolerances-v1"


def _episode_sums(data: Trajectories) -> dict[str, np.ndarray]:
    """Per episode: its length, return, and the sums and sums of squares of its states and
    actions (one ``np.add.reduceat`` per array, no loop over transitions)."""
    starts = data.episode_starts[:-1]
    obs = data.observations.astype(np.float64)
    act = data.actions.astype(np.float64)
    return {"length": np.diff(data.episode_starts).astype(np.float64),
            "return": np.add.reduceat(data.rewards.astype(np.float64), starts),
            "state": np.add.reduceat(obs, starts), "state_sq": np.add.reduceat(obs**2, starts),
            "action": np.add.reduceat(act, starts),
            "action_sq": np.add.reduceat(act**2, starts)}


def _statistics(sums: dict[str, np.ndarray], weights: np.ndarray) -> dict[str, np.ndarray]:
    """Every statistic of the episodes weighted by ``weights`` ([B, E] resample counts, or
    [1, E] ones): step-weighted moments of states and actions, episode-weighted length and
    return mean and std. Quartiles are computed apart (they do not come from sums)."""
    steps = weights @ sums["length"]
    out = {}
    for name in ("length", "return"):
        mean = weights @ sums[name] / weights.sum(axis=1)
        second = weights @ sums[name] ** 2 / weights.sum(axis=1)
        out[f"{name}_mean"] = mean
        out[f"{name}_std"] = np.sqrt(np.maximum(second - mean**2, 0.0))
    for name in ("state", "action"):
        mean = weights @ sums[name] / steps[:, None]
        second = weights @ sums[f"{name}_sq"] / steps[:, None]
        out[f"{name}_mean"] = mean
        out[f"{name}_std"] = np.sqrt(np.maximum(second - mean**2, 0.0))
    return out


def _quartiles(values: np.ndarray, rng: np.random.Generator) -> dict[str, tuple[float, float]]:
    draws = values[rng.integers(0, values.size, size=(BOOTSTRAP, values.size))]
    boot = np.quantile(draws, _QUARTILES, axis=1)
    point = np.quantile(values, _QUARTILES)
    return {f"q{int(q * 100)}": (float(p), float(b.std()))
            for q, p, b in zip(_QUARTILES, point, boot, strict=True)}


def _label_fingerprint(sums: dict[str, np.ndarray], rng: np.random.Generator
                       ) -> dict[str, Any]:
    """The statistics of one behaviour's episodes (their per-episode sums), each ``[value,
    standard error]`` (vectors as two lists)."""
    n = sums["length"].size
    point = _statistics(sums, np.ones((1, n)))
    counts = np.stack([np.bincount(rng.integers(0, n, n), minlength=n)
                       for _ in range(BOOTSTRAP)]).astype(np.float64)
    boot = _statistics(sums, counts)
    stats: dict[str, Any] = {}
    for name, value in point.items():
        stats[name] = [_rounded(value[0]), _rounded(boot[name].std(axis=0))]
    for name in ("length", "return"):
        for quartile, (value, se) in _quartiles(sums[name], rng).items():
            stats[f"{name}_{quartile}"] = [_rounded(value), _rounded(se)]
    return {"episodes": n, "statistics": stats}


def _rounded(values: Any) -> Any:
    """Six significant digits: far below any standard error, and a manifest that stays small."""
    rounded = np.asarray([float(f"{v:.6g}") for v in np.atleast_1d(values)])
    return rounded.tolist() if np.ndim(values) else float(rounded[0])


def _of_episodes(sums: dict[str, np.ndarray], labels: np.ndarray, episodes: np.ndarray,
                 tiers: dict[str, Any]) -> dict[str, Any]:
    rng = np.random.default_rng(_SEED)
    by_label = {}
    for label in np.unique(labels[episodes]):
        members = episodes[labels[episodes] == label]
        by_label[str(int(label))] = _label_fingerprint({k: v[members] for k, v in sums.items()},
                                                       rng)
    return {"format": FORMAT, "labels": by_label,
            "tiers": {k: tiers[k] for k in ("ordered", "apart") if k in tiers}}


def fingerprint(data: Trajectories) -> dict[str, Any]:
    """The dataset's fingerprint: per label (as a string key) its statistics, and the tier
    verdict recorded in its metadata, if any."""
    if not data.has_labels:
        raise MbbenchError(f"{data.metadata.get('id', 'dataset')}: a fingerprint needs the "
                           "behaviour label of every episode")
    return _of_episodes(_episode_sums(data), data.labels, np.arange(data.n_episodes),
                        data.metadata.get("collected_tiers") or {})


@dataclass(frozen=True)
class Finding:
    """One statistic outside its tolerance (or a structural difference, with z = inf)."""

    label: str
    statistic: str
    published: Any
    rebuilt: Any
    z: float

    def __str__(self) -> str:
        if not np.isfinite(self.z):
            return f"label {self.label}: {self.statistic} {self.published} -> {self.rebuilt}"
        return (f"label {self.label}: {self.statistic} {self.published:.4g} -> "
                f"{self.rebuilt:.4g} ({self.z:.1f} standard errors)")


def z_scores(a: dict[str, Any], b: dict[str, Any]) -> list[tuple[str, str, float, float, float]]:
    """(label, statistic[index], a's value, b's value, z) for every statistic both share, of
    the labels with at least ``MIN_JUDGED`` episodes on both sides."""
    out = []
    for label in sorted(set(a["labels"]) & set(b["labels"]), key=int):
        if min(a["labels"][label]["episodes"], b["labels"][label]["episodes"]) < MIN_JUDGED:
            continue
        sa, sb = a["labels"][label]["statistics"], b["labels"][label]["statistics"]
        for name in sorted(set(sa) & set(sb)):
            va, ea = (np.atleast_1d(np.asarray(x, dtype=np.float64)) for x in sa[name])
            vb, eb = (np.atleast_1d(np.asarray(x, dtype=np.float64)) for x in sb[name])
            if va.shape != vb.shape:
                out.append((label, f"{name} (shape)", float(va.size), float(vb.size), np.inf))
                continue
            se = np.sqrt(ea**2 + eb**2)
            diff = np.abs(va - vb)
            z = np.where(se > 0, diff / np.where(se > 0, se, 1.0),
                         np.where(diff > 0, np.inf, 0.0))
            for i in range(va.size):
                index = f"{name}[{i}]" if va.size > 1 else name
                out.append((label, index, float(va[i]), float(vb[i]), float(z[i])))
    return out


def compare(published: dict[str, Any], rebuilt: dict[str, Any], tolerance: float
            ) -> list[Finding]:
    """Everything in which ``rebuilt`` is not ``published``'s dataset: labels or episode counts
    that differ, another tier verdict, and each statistic more than ``tolerance`` standard
    errors away (labels of ``MIN_JUDGED`` episodes or more). Empty: equivalent."""
    check_format(published, "the published fingerprint")
    check_format(rebuilt, "the rebuild's fingerprint")
    findings = []
    for label in sorted(set(published["labels"]) ^ set(rebuilt["labels"]), key=int):
        where = "missing" if label in published["labels"] else "extra"
        findings.append(Finding(label, "behaviour", "present" if where == "missing" else "absent",
                                "absent" if where == "missing" else "present", np.inf))
    for label in sorted(set(published["labels"]) & set(rebuilt["labels"]), key=int):
        a, b = published["labels"][label]["episodes"], rebuilt["labels"][label]["episodes"]
        if a != b:
            findings.append(Finding(label, "episodes", a, b, np.inf))
    for key in ("ordered", "apart"):
        a, b = published.get("tiers", {}).get(key), rebuilt.get("tiers", {}).get(key)
        if a is not None and b is not None and a != b:
            findings.append(Finding("all", f"tiers {key}", a, b, np.inf))
    findings += [Finding(label, name, va, vb, z) for label, name, va, vb, z
                 in z_scores(published, rebuilt) if z > tolerance]
    return findings


def check_format(fp: dict[str, Any] | None, what: str) -> None:
    if not isinstance(fp, dict) or fp.get("format") != FORMAT or "labels" not in fp:
        raise MbbenchError(f"{what} is missing or of another format (want format {FORMAT}); "
                           "record one with `mbbench fingerprint ID --record` on a machine "
                           "where the version's bytes verify")


def measure_tolerance(data: Trajectories, splits: int = 50, seed: int = 0) -> dict[str, Any]:
    """The largest z between the two halves of each label's episodes, over ``splits`` random
    splits: the spread of two same-recipe collections that differ only in rollout seeds."""
    if not data.has_labels:
        raise MbbenchError("measuring a tolerance needs the behaviour label of every episode")
    rng = np.random.default_rng(seed)
    sums, labels = _episode_sums(data), data.labels
    largest = []
    for _ in range(splits):
        first = np.concatenate([rng.permutation(np.flatnonzero(labels == label))[
            : int(np.sum(labels == label)) // 2] for label in np.unique(labels)])
        second = np.setdiff1d(np.arange(data.n_episodes), first)
        a = _of_episodes(sums, labels, np.sort(first), {})
        b = _of_episodes(sums, labels, second, {})
        judged = [z for *_, z in z_scores(a, b) if np.isfinite(z)]
        if not judged:
            raise MbbenchError(f"no label has {2 * MIN_JUDGED} episodes or more, so no half "
                               "is large enough to measure a tolerance on")
        largest.append(max(judged))
    return {"max_z": float(np.max(largest)), "median_max_z": float(np.median(largest)),
            "splits": splits, "episodes": int(data.n_episodes)}


def read_tolerances(path: str | Path = TOLERANCES_FILE) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        return {}
    return dict(read_json(path, expect_format=TOLERANCES_FORMAT,
                          kind="fingerprint tolerances")["tasks"])


def tolerance_for(task: str, path: str | Path = TOLERANCES_FILE) -> float:
    """The measured tolerance of ``task`` (standard errors), or a clear error."""
    tolerances = read_tolerances(path)
    if task not in tolerances:
        raise MbbenchError(f"no measured fingerprint tolerance for task {task!r} in {path}; "
                           f"measure it: `mbbench fingerprint ID --measure-tolerance`")
    return float(tolerances[task]["tolerance"])


def record_tolerance(task: str, datasets: Sequence[str], measured: Sequence[dict[str, Any]],
                     path: str | Path = TOLERANCES_FILE) -> float:
    """Keep the largest measured split-half z of ``task``'s datasets as its tolerance. The
    measurements of the task's other datasets stay (a new version does not erase what its
    predecessors measured); a dataset measured again replaces its own."""
    tolerances = read_tolerances(path)
    earlier = tolerances.get(task, {})
    kept = {d: m for d, m in zip(earlier.get("datasets", []), earlier.get("measured", []),
                                 strict=True) if d not in datasets}
    kept |= dict(zip(datasets, measured, strict=True))
    tolerance = max(m["max_z"] for m in kept.values())
    tolerances[task] = {"tolerance": round(tolerance, 3), "datasets": list(kept),
                        "measured": list(kept.values()),
                        "how": "largest z between random halves of each label's episodes"}
    write_json_atomic(path, {"format": TOLERANCES_FORMAT, "tasks": dict(sorted(
        tolerances.items()))})
    return tolerance
