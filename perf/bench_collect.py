"""Collection throughput: ``run_episodes`` against stepping the raw env with random actions.

The baseline is the cheapest possible loop in the same run: one ``gym.make`` env stepped with
``action_space.sample()``, reset when an episode ends, nothing recorded. Collection adds batched
policy inference, per-episode seeded noise, recording and the final gather into
``Trajectories``. Both run the same number of transitions; the ratio is
collection steps/s divided by raw steps/s (target >= 0.5 on Hopper).

The policy is a weights-only policy: ``--policy PATH`` (e.g. a zoo entry, without suffix) or,
by default, a freshly initialised SB3 PPO actor exported to a temporary folder.

Run: python perf/bench_collect.py [--task hopper] [--steps 20000] [--envs 1 4 8]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from mbbench.generate.envs import make_env
from mbbench.generate.policy_io import export_sb3_policy, load_policy
from mbbench.generate.rollout import run_episodes
from mbbench.tasks import get_task


def raw_steps_per_second(task, steps: int) -> float:
    env = make_env(task)
    env.reset(seed=0)
    env.action_space.seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def fresh_policy(task, folder: Path) -> Path:
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", make_env(task), seed=0, device="cpu")
    export_sb3_policy(model, folder / "fresh")
    return folder / "fresh"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--task", default="hopper")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 4, 8])
    parser.add_argument("--policy", help="weights-only policy path (default: a fresh PPO actor)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    task = get_task(args.task)
    with tempfile.TemporaryDirectory() as tmp:
        policy = load_policy(args.policy or fresh_policy(task, Path(tmp)))
        raw = raw_steps_per_second(task, args.steps)
        print(f"{task.name}: raw env, random actions: {raw:,.0f} steps/s ({args.steps:,} steps)")
        print(f"{'envs':>4} {'steps/s':>9} {'ratio to raw':>12} {'episodes':>8}")
        for n_envs in args.envs:
            start = time.perf_counter()
            out = run_episodes(task, policy, first_seed=0, sigma=0.2, n_envs=n_envs,
                               budget_transitions=args.steps)
            rate = out.data.n_transitions / (time.perf_counter() - start)
            print(f"{n_envs:>4} {rate:>9,.0f} {rate / raw:>12.2f} {out.data.n_episodes:>8}")


if __name__ == "__main__":
    main()
