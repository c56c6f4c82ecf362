"""Stage 1, train: one stable-baselines3 run per seed, with evaluated weights-only checkpoints.

A seed's folder holds

    progress.json        the commit record: every evaluated checkpoint, ``done`` when finished
    checkpoints/step-N   weights-only policy (``.pt`` + ``.json``, see ``policy_io``)
    resume/              SB3's own files to continue training (cloudpickle: local use only)

At each checkpoint (at the start of a rollout once ``checkpoint_every`` more steps have passed,
so the weights are those after an update; step 0 is the untrained policy) the deterministic
policy is exported, reloaded from its weights-only files and evaluated on fixed seeds, so the
return recorded is the return of exactly what is shipped. Then ``resume/`` is replaced and
finally ``progress.json``: ``resume/`` is never behind the record, so after a kill the run
continues from the newest resume files and redoes at most one checkpoint's work.

Resuming is not bit-identical to an uninterrupted run: SB3's files do not hold the simulators'
mid-episode states, so the envs restart episodes when training continues.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.callbacks import BaseCallback
from tqdm.auto import tqdm

from mbbench.atomic import read_json, replace_directory, write_json_atomic
from mbbench.errors import MbbenchError
from mbbench.generate.envs import make_env
from mbbench.generate.policy_io import export_sb3_policy, load_policy
from mbbench.generate.rollout import Rollouts, run_episodes
from mbbench.tasks import EVAL_SEED, Recipe, Task, get_task

PROGRESS = "progress.json"


@dataclass(frozen=True)
class TrainJob:
    """One seed of one task: everything a worker process needs."""

    task: str
    preset: str
    seed: int
    directory: str
    progress: bool = False


def read_progress(directory: str | Path) -> dict[str, Any] | None:
    """A seed's commit record, or None before its first checkpoint."""
    path = Path(directory) / PROGRESS
    if not path.is_file():
        return None
    return read_json(path, "; delete the seed's folder to retrain it")


def evaluate_policy(task: Task, recipe: Recipe, weights: str | Path,
                    n_episodes: int | None = None, first_seed: int = EVAL_SEED,
                    sigma: float = 0.0) -> Rollouts:
    """Episodes of the weights-only policy on ``n_episodes`` fixed seeds from ``first_seed``
    (default: the recipe's evaluation episodes from EVAL_SEED). ``sigma = 0`` evaluates the
    deterministic actor; the recipe's exploration sigma evaluates the behaviour policy that
    generates the data (the actor plus the collection noise)."""
    n_episodes = recipe.eval_episodes if n_episodes is None else n_episodes
    return run_episodes(task, load_policy(weights), first_seed=first_seed, sigma=sigma,
                        n_envs=min(recipe.collect_envs, n_episodes), n_episodes=n_episodes)


def train_seed(job: TrainJob) -> dict[str, Any]:
    """Train (or finish training) one seed; return its final progress record."""
    torch.set_num_threads(1)  # small MLPs: one thread is fastest and workers do not fight
    directory = Path(job.directory)
    record = read_progress(directory)
    task = get_task(job.task)
    recipe = task.recipe(job.preset)
    if record is not None:
        record = _record_to_continue(record, recipe.train_steps, directory)
    if record is not None and record.get("done"):
        return record
    if record is None:
        record = {"task": task.name, "preset": job.preset, "seed": job.seed,
                  "algorithm": recipe.algorithm, "env_id": task.env_id,
                  "train_steps": recipe.train_steps, "checkpoints": [], "resumed_at": [],
                  "done": False}
    model, env = _build_or_resume(task, recipe, job.seed, directory)
    if model.num_timesteps > 0:
        record["resumed_at"].append(int(model.num_timesteps))
    checkpointer = _Checkpointer(task, recipe, directory, record, job.progress)
    try:
        remaining = recipe.train_steps - model.num_timesteps
        if remaining > 0:
            model.learn(remaining, callback=checkpointer,
                        reset_num_timesteps=model.num_timesteps == 0)
        checkpointer.model = model
        checkpointer.checkpoint(final=True)
    finally:
        checkpointer.close()
        env.close()
    return record


def _record_to_continue(record: dict[str, Any], train_steps: int, directory: Path
                        ) -> dict[str, Any] | None:
    """The record the run goes on with, or None to train afresh.

    A record continues only together with the resume files it was written beside. Without
    them (``resume/`` is never committed, see ``zoo/training``, so a seed cut off on another
    machine arrives without it) a fresh model would append a second step-0 curve to the old
    record; the cut-off record is dropped instead. A finished record whose budget grew cannot
    be continued without them, and is refused rather than silently retrained."""
    finished = bool(record.get("done"))
    record = _extend_or_reuse(record, train_steps, directory)
    if record.get("done") or (directory / "resume" / "model.zip").is_file():
        return record
    if finished:
        raise MbbenchError(f"{directory}: the recipe asks for {train_steps:,} steps, more than "
                           f"were trained, but resume/ is missing, so the training cannot "
                           f"continue; move the folder away to train afresh")
    return None


def _extend_or_reuse(record: dict[str, Any], train_steps: int, directory: Path
                     ) -> dict[str, Any]:
    """A finished record of a shorter budget is reopened, so the recipe's longer budget
    continues from its last resume files (Hammer's 240k steps went on to 1M): before, ``done``
    alone counted and a lengthened recipe silently reused the short training. A record longer
    than the recipe is refused: its checkpoints beyond the budget would enter the selection."""
    trained = int(record.get("train_steps", train_steps))
    if trained > train_steps:
        raise MbbenchError(f"{directory}: trained for {trained:,} steps, but the recipe asks "
                           f"for {train_steps:,}; move the folder away to train afresh")
    if trained < train_steps:
        record = {**record, "train_steps": train_steps, "done": False}
    return record


def _algorithm(name: str):
    from stable_baselines3 import PPO, SAC, TD3

    algorithms = {"PPO": PPO, "SAC": SAC, "TD3": TD3}
    if name not in algorithms:
        raise MbbenchError(f"unknown algorithm {name!r}; known: {', '.join(algorithms)}")
    return algorithms[name]


def _build_or_resume(task: Task, recipe: Recipe, seed: int, directory: Path):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    env = make_vec_env(lambda: make_env(task), n_envs=recipe.n_envs, seed=seed)
    resume = directory / "resume"
    algorithm = _algorithm(recipe.algorithm)
    if (resume / "model.zip").is_file():
        if recipe.vecnormalize:
            env = VecNormalize.load(str(resume / "vecnormalize.pkl"), env)
        model = algorithm.load(resume / "model.zip", env=env, device="cpu")
        if (resume / "replay.pkl").is_file():
            model.load_replay_buffer(resume / "replay.pkl")
        return model, env
    if recipe.vecnormalize:
        env = VecNormalize(env, norm_obs=True, norm_reward=True)
    model = algorithm("MlpPolicy", env, seed=seed, device="cpu", verbose=0,
                      **recipe.algorithm_kwargs())
    return model, env


class _Checkpointer(BaseCallback):
    """Exports, evaluates and commits a checkpoint every ``checkpoint_every`` steps."""

    def __init__(self, task: Task, recipe: Recipe, directory: Path, record: dict[str, Any],
                 progress: bool):
        super().__init__()
        self.task, self.recipe, self.directory, self.record = task, recipe, directory, record
        done = [c["step"] for c in record["checkpoints"]]
        self.next_step = (max(done) + recipe.checkpoint_every) if done else 0
        self.bar = tqdm(total=recipe.train_steps, desc=f"{task.name} seed {record['seed']}",
                        disable=not progress, leave=False)

    def _on_step(self) -> bool:
        self.bar.n = min(self.num_timesteps, self.recipe.train_steps)
        return True

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self.next_step:
            self.checkpoint()

    def checkpoint(self, final: bool = False) -> None:
        step = int(self.model.num_timesteps)
        evaluated = any(c["step"] == step for c in self.record["checkpoints"])
        if evaluated and not final:
            return
        if not evaluated:
            self._evaluate(step)
        self._save_resume()
        self.record["done"] = final
        write_json_atomic(self.directory / PROGRESS, self.record)
        self.next_step = step + self.recipe.checkpoint_every

    def _evaluate(self, step: int) -> None:
        env = self.model.get_env()
        obs_rms = getattr(env, "obs_rms", None)
        name = f"checkpoints/step-{step:09d}"
        sha = export_sb3_policy(
            self.model, self.directory / name, obs_rms=obs_rms,
            epsilon=getattr(env, "epsilon", 1e-8), clip_obs=getattr(env, "clip_obs", 10.0),
            extra={"task": self.task.name, "seed": self.record["seed"], "step": step},
        )
        rollouts = evaluate_policy(self.task, self.recipe, self.directory / name)
        returns = rollouts.data.episode_returns
        self.record["checkpoints"].append({
            "step": step, "weights": name, "sha256": sha, **rollouts.summary(),
            "returns": returns.astype(float).round(4).tolist(),
        })
        tqdm.write(f"{self.task.name} seed {self.record['seed']} step {step}: return "
                   f"{returns.mean():.1f} +- {returns.std():.1f}")

    def _save_resume(self) -> None:
        staged = self.directory / ".resume-staging"
        shutil.rmtree(staged, ignore_errors=True)
        staged.mkdir(parents=True)
        self.model.save(staged / "model.zip")
        env = self.model.get_env()
        if hasattr(env, "obs_rms"):
            env.save(str(staged / "vecnormalize.pkl"))
        if hasattr(self.model, "replay_buffer"):
            self.model.save_replay_buffer(staged / "replay.pkl")
        replace_directory(staged, self.directory / "resume")

    def close(self) -> None:
        self.bar.close()
