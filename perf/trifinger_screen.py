"""Screen candidate TriFinger behaviours before they become a recipe: can the methods tell
them apart, and do their tiers hold?

Push ``-v0`` collected every behaviour from the same episode seeds (``seed_stride=0``): the
same cube poses, goals and noise for all six. The goal and the cube's start are most of a
state's variance and stay put for a whole episode, so every method grouped the episodes by their
seed, one episode of each behaviour per group, and scored an ARI near 0. This rolls each
candidate out (controller plus the recipe's N(0, sigma) torque noise) on episode seeds of its
own (``--same-seeds``: v0's layout, to show the confound), caches each candidate's episodes, and
on the mixed set prints every candidate's return and success, then the ARI of kmeans-taat,
pg-kmeans (told K) and pg-kmeans-refined (not told). ``--pairs`` adds kmeans-taat's ARI on
every pair of candidates alone (told K = 2): which behaviours TAAT can tell apart two at a time.

Run: python perf/trifinger_screen.py [--task trifinger-push] [--episodes 10] [--same-seeds]
         [--candidates FILE.json] [--pairs]   ({"name": {"tier": ..., "params": {...}}, ...})
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
from pathlib import Path

import numpy as np
from sklearn.neural_network import MLPClassifier
from sklearn.preprocessing import StandardScaler

from mbbench.d4rl_io import read_d4rl_file, write_npz
from mbbench.data import Trajectories
from mbbench.evaluation.evaluate import evaluate
from mbbench.generate.envs import make_env
from mbbench.generate.rollout import run_episodes
from mbbench.generate.trifinger_controller import ControllerParams, CubeController
from mbbench.tasks import TRIFINGER_SIGMA, get_task

#: The first round of Push candidates: every behaviour its own contact layout (turn), approach
#: height, damping, grip and force noise (with its own stream), so that they differ throughout.
CANDIDATES = {
    "idle": {"tier": "floor", "params": {"carry": 0.0}},
    "surround-firm": {"tier": "expert", "params": {"grip": 0.5, "kd": 0.6, "approach": 0.02,
                                                   "force_noise": 0.05, "noise_seed": 1}},
    "surround-high": {"tier": "expert", "params": {"grip": 0.15, "kd": 1.2, "approach": 0.045,
                                                   "turn": 30.0, "kp": 220.0, "max_force": 1.0,
                                                   "force_noise": 0.1, "noise_seed": 2}},
    "push-low": {"tier": "intermediate", "params": {"grasp": "push", "carry": 0.9,
                                                    "grip": 0.35, "approach": 0.012,
                                                    "kd": 0.3, "force_noise": 0.15,
                                                    "noise_seed": 3}},
    "push-wide": {"tier": "intermediate", "params": {"grasp": "push", "carry": 1.4,
                                                     "turn": -15.0, "grip": 0.1, "kd": 1.0,
                                                     "approach": 0.035, "force_noise": 0.05,
                                                     "noise_seed": 4}},
    "surround-slack": {"tier": "weak", "params": {"carry": 0.4, "grip": 0.05, "kd": 0.2,
                                                  "turn": -30.0, "approach": 0.03,
                                                  "max_force": 0.5, "force_noise": 0.2,
                                                  "noise_seed": 5}},
    "push-lazy": {"tier": "weak", "params": {"grasp": "push", "carry": 0.25, "grip": 0.6,
                                             "kd": 1.5, "approach": 0.05, "turn": 15.0,
                                             "kp": 100.0, "force_noise": 0.0, "noise_seed": 6}},
}
FIRST_SEED = 7_000_000  # apart from the recipes' collection and select seeds
SEED_STRIDE = 10_000  # candidate i's episodes start at FIRST_SEED + i * SEED_STRIDE


def rollouts(task_name: str, params: dict, episodes: int, first_seed: int, sigma: float,
             cache: Path) -> tuple[Trajectories, float | None]:
    """One candidate's episodes (cached by task, parameters, seeds, noise and count) and
    success rate."""
    key = hashlib.sha256(json.dumps([task_name, params, episodes, sigma, first_seed],
                                    sort_keys=True).encode()).hexdigest()[:16]
    path, meta = cache / f"{key}.npz", cache / f"{key}.json"
    if path.exists() and meta.exists():
        return read_d4rl_file(path), json.loads(meta.read_text())["success_rate"]
    task = get_task(task_name)
    env = make_env(task)
    layout = env.unwrapped.layout
    env.close()
    policy = CubeController(ControllerParams(**params), layout)
    run = run_episodes(task, policy, first_seed=first_seed, sigma=sigma, n_envs=1,
                       n_episodes=episodes, progress=True, desc=str(params)[:40])
    cache.mkdir(parents=True, exist_ok=True)
    write_npz(run.data, path)
    meta.write_text(json.dumps({"params": params, "success_rate": run.success_rate}))
    return run.data, run.success_rate


def supervised_accuracy(mixed: Trajectories, train_share: float = 0.7) -> tuple[float, float]:
    """(step, episode) accuracy of an MLP told the labels, trained on the first ``train_share``
    of each behaviour's episodes and tested on the rest (an episode by its summed log-odds):
    how far the behaviours can be told apart at all, whatever a clustering makes of it."""
    episode = mixed.episode_index
    rank = np.zeros(mixed.n_episodes)
    for label in np.unique(mixed.labels):
        own = np.flatnonzero(mixed.labels == label)
        rank[own] = np.arange(own.size) / own.size
    train = rank[episode] < train_share
    features = np.hstack([mixed.observations, mixed.actions])
    scaler = StandardScaler().fit(features[train])
    steps = mixed.step_labels()
    model = MLPClassifier((128, 128), max_iter=60, random_state=0).fit(
        scaler.transform(features[train]), steps[train])
    log_p = np.log(model.predict_proba(scaler.transform(features[~train])) + 1e-9)
    step_accuracy = float((log_p.argmax(axis=1) == steps[~train]).mean())
    tested = episode[~train]
    votes = np.zeros((mixed.n_episodes, log_p.shape[1]))
    np.add.at(votes, tested, log_p)
    held = np.unique(tested)
    return step_accuracy, float((votes[held].argmax(axis=1) == mixed.labels[held]).mean())


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--task", default="trifinger-push")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--candidates", type=Path)
    parser.add_argument("--sigma", type=float, default=TRIFINGER_SIGMA,
                        help="the collection's torque noise, Nm")
    parser.add_argument("--same-seeds", action="store_true",
                        help="every candidate on the same episode seeds (v0's collection)")
    parser.add_argument("--cache", type=Path, default=Path("runs/trifinger-screen"))
    parser.add_argument("--pairs", action="store_true",
                        help="also kmeans-taat on every pair of candidates alone")
    args = parser.parse_args()
    candidates = (json.loads(args.candidates.read_text()) if args.candidates else CANDIDATES)
    parts, names = [], []
    for index, (name, spec) in enumerate(candidates.items()):
        first_seed = FIRST_SEED + (0 if args.same_seeds else index * SEED_STRIDE)
        data, success = rollouts(args.task, spec["params"], args.episodes, first_seed,
                                 args.sigma, args.cache)
        returns = data.episode_returns
        print(f"{name:16s} {spec['tier']:12s} return {returns.mean():7.1f} +- {returns.std():5.1f}"
              f"  success {success:.0%}", flush=True)
        if spec["tier"] != "floor":
            parts.append(data.with_labels(np.full(data.n_episodes, len(parts))))
            names.append(name)
    mixed = Trajectories.concatenate(parts)
    step_accuracy, episode_accuracy = supervised_accuracy(mixed)
    print(f"told the labels: step accuracy {step_accuracy:.2f}, episode accuracy "
          f"{episode_accuracy:.2f} (chance {1 / len(parts):.2f})", flush=True)
    for method in ("kmeans-taat", "pg-kmeans", "pg-kmeans-refined"):
        row = evaluate(method, mixed)
        print(f"{method:18s} ARI {row.ari:.3f}  episode ARI {row.ari_episode:.3f}  "
              f"K {row.k_estimated}  {row.time_s:.1f} s", flush=True)
    if args.pairs:
        for (i, first), (j, second) in itertools.combinations(enumerate(names), 2):
            pair = Trajectories.concatenate(
                [parts[i].with_labels(np.zeros(parts[i].n_episodes, int)),
                 parts[j].with_labels(np.ones(parts[j].n_episodes, int))])
            print(f"pair {first} / {second}: kmeans-taat episode ARI "
                  f"{evaluate('kmeans-taat', pair).ari_episode:.3f}", flush=True)


if __name__ == "__main__":
    main()
