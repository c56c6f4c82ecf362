"""Stage 3, collect: roll every selected behaviour policy out with exploration noise.

Behaviour ``label`` uses episode seeds ``collect_seed + label * seed_stride + j`` (the recipe's;
a stride of 0 gives every behaviour the same seeds), or those the job's start plan gives it (a
recipe's ``matched_starts``, :mod:`.start_plan`); each is the env reset seed and the seed of
the episode's N(0, sigma) action noise, see ``rollout``. It keeps whole episodes until
``transitions_per_policy`` is reached (or collects ``episodes_per_policy`` of them, the
fresh-data suite's), and is written to
``collect/behaviour-<label>.npz`` with a ``.json`` record. A finished behaviour whose record
matches the policy's sha256 and the recipe is skipped, so a killed stage resumes where it was.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mbbench.atomic import write_json_atomic
from mbbench.d4rl_io import write_npz
from mbbench.errors import MbbenchError
from mbbench.generate.policy_io import file_sha256, hashed_file, load_policy, policy_files
from mbbench.generate.rollout import run_episodes
from mbbench.tasks import COLLECT_SEED, SEED_STRIDE, get_task


@dataclass(frozen=True)
class CollectJob:
    """One behaviour policy of one task: its weights and where its rollouts go."""

    task: str
    preset: str
    label: int
    weights: str  # weights-only policy path without suffix
    sha256: str  # expected sha256 of the weights file
    out: str  # .npz path
    progress: bool = False
    seeds: tuple[int, ...] = ()  # the start plan's episode seeds; empty: from the stride


def first_episode_seed(label: int, collect_seed: int = COLLECT_SEED,
                       stride: int = SEED_STRIDE) -> int:
    """Behaviour ``label``'s first episode seed (stride 0: every behaviour shares the seeds)."""
    return collect_seed + label * stride


def record_path(out: str | Path) -> Path:
    return Path(out).with_suffix(".json")


def expected_record(job: CollectJob) -> dict[str, Any]:
    """The parts of a behaviour's record that must match for its rollouts to be reused."""
    recipe = get_task(job.task).recipe(job.preset)
    record = {"label": job.label, "policy_sha256": job.sha256,
              "budget_transitions": recipe.transitions_per_policy,
              "sigma": recipe.exploration_sigma, "n_envs": recipe.collect_envs}
    if job.seeds:
        record["episode_seeds"] = list(job.seeds)
    else:
        record["first_episode_seed"] = first_episode_seed(job.label, recipe.collect_seed,
                                                          recipe.seed_stride)
    if recipe.episodes_per_policy:
        record["budget_episodes"] = recipe.episodes_per_policy
    return record


def is_collected(job: CollectJob) -> bool:
    path = record_path(job.out)
    if not (path.is_file() and Path(job.out).is_file()):
        return False
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError:
        return False
    return all(record.get(k) == v for k, v in expected_record(job).items())


def check_policy_file(weights: str | Path, sha256: str) -> None:
    """The policy's files exist and the hashed one (weights, or a controller's parameters)
    has the recorded sha256."""
    if not all(p.is_file() for p in policy_files(weights)):
        raise MbbenchError(f"{Path(weights)}: policy file missing (.pt or .json)")
    path = hashed_file(weights)
    actual = file_sha256(path)
    if actual != sha256:
        raise MbbenchError(f"{path}: sha256 mismatch (manifest {sha256[:12]}, file "
                           f"{actual[:12]}); the policy was changed or corrupted")


def collect_behaviour(job: CollectJob) -> dict[str, Any]:
    """Collect one behaviour's rollouts (or reuse finished ones); return its record."""
    if is_collected(job):
        return json.loads(record_path(job.out).read_text())
    torch.set_num_threads(1)
    check_policy_file(job.weights, job.sha256)
    recipe = get_task(job.task).recipe(job.preset)
    if job.seeds:
        episodes = {"seeds": np.array(job.seeds, dtype=np.int64)}
    else:
        episodes = {"first_seed": first_episode_seed(job.label, recipe.collect_seed,
                                                     recipe.seed_stride),
                    **({"n_episodes": recipe.episodes_per_policy} if recipe.episodes_per_policy
                       else {"budget_transitions": recipe.transitions_per_policy})}
    rollouts = run_episodes(
        get_task(job.task), load_policy(job.weights), **episodes,
        sigma=recipe.exploration_sigma, n_envs=recipe.collect_envs, progress=job.progress,
        desc=f"{job.task} behaviour {job.label}",
    )
    data = rollouts.data.with_labels(np.full(rollouts.data.n_episodes, job.label))
    write_npz(data, job.out)
    record = {**expected_record(job), "n_episodes": data.n_episodes,
              "n_transitions": data.n_transitions, "sha256": data.sha256(),
              "mean_return": float(data.episode_returns.mean())}
    if rollouts.success_rate is not None:
        record["success_rate"] = rollouts.success_rate
    write_json_atomic(record_path(job.out), record)
    return record
