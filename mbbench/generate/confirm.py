"""Part of stage 2, select: re-evaluate the contending checkpoints on many fresh episodes.

Training evaluates every checkpoint on ``Recipe.eval_episodes`` episodes, which is enough where
returns vary little between episodes. Where a return is a success rate in disguise (Hammer: an
episode either drives the nail, 10,000-20,000, or does not, about -100 to -230), a few episodes
give a standard error of a third of the tier scale, so the tiers would be drawn by luck. A
recipe with ``select_episodes > 0`` therefore re-evaluates, before the tiers are assigned, the
checkpoints that decide the selection (:func:`~mbbench.generate.selection.contenders`) on that many
episodes from seeds ``CONFIRM_SEED``, ``CONFIRM_SEED + 1``, ..., disjoint from the training
evaluation's; the new returns can bring in new contenders, which are re-evaluated in turn until
none is left. Checkpoints that never contend keep their training estimate.

Each result is written to ``confirm.json`` (keyed by the weights' sha256, with the episode count
and first seed it was measured with) as soon as it arrives, so a killed select stage resumes
and a finished one costs nothing to rerun.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mbbench.atomic import read_json, write_json_atomic
from mbbench.generate.collect import check_policy_file
from mbbench.generate.selection import Checkpoint, contenders
from mbbench.generate.train import evaluate_policy
from mbbench.parallel import run_parallel
from mbbench.tasks import CONFIRM_SEED, get_task

CACHE = "confirm.json"


@dataclass(frozen=True)
class ConfirmJob:
    """One checkpoint to re-evaluate: everything a worker process needs."""

    task: str
    preset: str
    weights: str
    sha256: str


def evaluate_checkpoint(job: ConfirmJob) -> dict[str, Any]:
    """Mean and std of the deterministic policy's return over the recipe's select_episodes."""
    check_policy_file(job.weights, job.sha256)
    task = get_task(job.task)
    recipe = task.recipe(job.preset)
    returns = evaluate_policy(task, recipe, job.weights, recipe.select_episodes, CONFIRM_SEED)
    return {"sha256": job.sha256, "return_mean": float(returns.mean()),
            "return_std": float(returns.std()), "episodes": recipe.select_episodes,
            "first_seed": CONFIRM_SEED}


def confirm_returns(checkpoints: Sequence[Checkpoint], task: str, preset: str,
                    floor: float | None, folder: str | Path, workers: int = 1,
                    backend: str = "loky",
                    progress: bool = False) -> tuple[list[Checkpoint], dict[str, Any]]:
    """``checkpoints`` with every contender's return replaced by its re-evaluated one, and the
    record of what was re-evaluated (for the selection's metadata)."""
    episodes = get_task(task).recipe(preset).select_episodes
    path = Path(folder) / CACHE
    cache = read_json(path, "; delete it to re-evaluate") if path.is_file() else {}
    measured = {sha: r for sha, r in cache.items()
                if (r.get("episodes"), r.get("first_seed")) == (episodes, CONFIRM_SEED)}
    while True:
        current = [_with_measured(c, measured) for c in checkpoints]
        todo = [c for c in contenders(current, task, floor) if c.sha256 not in measured]
        if not todo:
            break
        jobs = [ConfirmJob(task, preset, c.weights, c.sha256) for c in todo]
        for result in run_parallel(evaluate_checkpoint, jobs, workers=workers, backend=backend,
                                   progress=progress, desc="re-evaluate contenders"):
            measured[result["sha256"]] = result
            write_json_atomic(path, measured)
    record = {"episodes": episodes, "first_seed": CONFIRM_SEED, "checkpoints": [
        {"seed": c.seed, "step": c.step, "training_return_mean": c.return_mean,
         "return_mean": measured[c.sha256]["return_mean"],
         "return_std": measured[c.sha256]["return_std"]}
        for c in checkpoints if c.sha256 in measured]}
    return current, record


def _with_measured(checkpoint: Checkpoint, measured: dict[str, dict]) -> Checkpoint:
    result = measured.get(checkpoint.sha256)
    if result is None:
        return checkpoint
    return dataclasses.replace(checkpoint, return_mean=result["return_mean"],
                               return_std=result["return_std"])
