"""Does a scripted controller lift the cube on TriFinger Lift? One episode, traced.

Lift is not a task of the board yet: no controller built so far lifts the simulated cube. This
steps ``mbbench/TriFingerLift-v0`` under one controller (no collection noise) and prints, every
``--every`` steps, the cube's position, which fingertips press it, their heights and which
joints sit at the torque limit, then the cube's highest point against the goal's height.

Run: python perf/trifinger_lift_probe.py '{"grip": 1.0, "min_contacts": 3}' [--seed S]
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

from mbbench.generate.trifinger_controller import TORQUE_LIMIT, ControllerParams, CubeController
from mbbench.generate.trifinger_env import register_trifinger_envs


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("params", help="controller parameters as JSON")
    parser.add_argument("--seed", type=int, default=7_000_004)
    parser.add_argument("--steps", type=int, default=900)
    parser.add_argument("--every", type=int, default=150)
    args = parser.parse_args()
    register_trifinger_envs()
    env = gym.make("mbbench/TriFingerLift-v0")
    layout = env.unwrapped.layout
    controller = CubeController(ControllerParams(**json.loads(args.params)), layout)
    obs, _ = env.reset(seed=args.seed)
    goal_z = float(layout.take(obs, "desired_goal/object_keypoints").reshape(8, 3)[:, 2].mean())
    highest = 0.0
    for t in range(args.steps):
        action = controller(obs)
        obs, reward, *_ = env.step(action)
        cube = layout.take(obs, "camera_observation/object_position")
        highest = max(highest, float(cube[2]))
        if t % args.every == 0:
            tips = layout.take(obs, "robot_observation/fingertip_position").reshape(3, 3)
            print(f"step {t:4d}  cube {np.round(cube, 3)}  pressing "
                  f"{controller.last_contacts.astype(int).ravel()}  tip z {np.round(tips[:, 2], 3)}"
                  f"  at limit {(np.abs(action) > 0.98 * TORQUE_LIMIT).astype(int)}"
                  f"  reward {reward:.2f}")
    print(f"cube highest {highest:.3f} m (at rest 0.0325), goal {goal_z:.3f} m")
    env.close()


if __name__ == "__main__":
    main()
