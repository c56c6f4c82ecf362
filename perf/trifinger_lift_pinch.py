"""A two-finger pinch that lifts the cube on TriFinger Lift, in phases (a diagnostic, not a zoo
policy: it keeps a phase from step to step, and it lifts from too few start poses yet).

What is new against the earlier Lift probes (docs/generation.md, "Lift"):

* the pinch axis is one of the cube's face normals, chosen once (the pair of fingers and the
  face whose approach points lie nearest those fingers' rest tips) and then fixed;
* the squeeze and the lift are separate forces: the squeeze is a spring toward a point
  ``depth`` inside the cube, clipped to ``squeeze_max``; the vertical force is a spring toward
  each fingertip's *own* height target, clipped to ``vmax`` on its own, so a large squeeze no
  longer shrinks the lift to nothing (the earlier grasps clipped the two together);
* each fingertip's height target starts at its own height when the lift begins and rises
  ``rate`` per step: one common target tilted the cube, the tip above it pushed down and
  the one below pushed up.

Once, it lifted the cube to the goal's height: on seed 7,000,004, with the cube placed by
``perf/trifinger_lift_balanced.py``'s push, it rose to 0.091 m (goal 0.093 m) and stayed
there to the episode's end (900 steps); carrying it toward the goal's xy then stalled under
0.3 N and dropped it above 0.6 N. With the cube placed by the board's push controller (this
script) the same seed and seven others (7,000,000-7,000,007) reach 0.033-0.066 m: where the
push leaves the cube decides whether the pinch holds, and the push to a point often stalls
short of it. So the forces can lift the cube; a placement that ends where a pinch reaches
it square to a face is what is missing.

Run (one episode traced; every PinchSettings field as JSON):
    python perf/trifinger_lift_pinch.py '{"carry": 0.0}' --seed 7000004
or a summary line per episode over several seeds:
    python perf/trifinger_lift_pinch.py '{"place_radius": 0.015}' --seed 7000000 --episodes 8
"""

from __future__ import annotations

import argparse
import itertools
import json
from dataclasses import dataclass, fields, replace

import gymnasium as gym
import numpy as np

from mbbench.generate.trifinger_controller import (
    CUBE_HALF_WIDTH,
    TIP_RADIUS,
    TORQUE_LIMIT,
    ControllerParams,
    CubeController,
)
from mbbench.generate.trifinger_env import register_trifinger_envs


@dataclass(frozen=True)
class PinchSettings:
    depth: float = 0.02  # how far inside the cube each squeezing tip aims, m
    squeeze_max: float = 2.0  # longest squeeze force, N
    kp: float = 200.0  # squeeze stiffness, N/m
    lift_kp: float = 300.0  # height stiffness, N/m
    vmax: float = 0.8  # largest vertical force per tip, N
    kd: float = 0.6  # fingertip damping, N s/m
    rate: float = 0.006  # how far each tip's height target rises per step, m
    below: float = 0.006  # how far under the cube's centre height the tips press, m
    approach_out: float = 0.03  # the approach points' distance outside the contacts, m
    settle: int = 40  # steps of squeezing before the lift
    carry: float = 0.0  # force toward the goal's xy once lifted, N (fading within 2 cm)
    carry_above: float = 0.05  # cube height from which it carries, m
    place_steps: int = 400  # longest push toward the place before the pinch starts anyway
    place_radius: float = 0.02  # the push ends within this of the arena's centre, m
    reachable: float = 0.17  # approach points farther from the arena's centre are out of reach


class PinchLift:
    """Place, approach, squeeze, lift: one episode's phases (reset with each episode)."""

    def __init__(self, layout, settings: PinchSettings) -> None:
        self.s = settings
        self.layout = layout
        self.pusher = _PushTo(ControllerParams(), layout)
        self.model = self.pusher.model
        self.phase, self.since, self.axis, self.pair, self.heights = "place", 0, 0.0, (0, 2), None
        self.saturated = 0

    def _take(self, obs: np.ndarray, key: str) -> np.ndarray:
        return self.layout.take(obs[None], key)[0]

    def _pinch(self, cube: np.ndarray, yaw: float) -> tuple[float, tuple[int, int], float]:
        """(cost, (finger a, finger b), axis): a's contact on the face whose normal is the
        axis, b's on the opposite face; cost = the approach points' distances to the two
        fingers' rest tips, +10 where one is out of reach."""
        reach = CUBE_HALF_WIDTH + TIP_RADIUS + self.s.approach_out
        best = (np.inf, (0, 2), 0.0)
        for (a, b), face in itertools.product(itertools.permutations(range(3), 2), range(4)):
            axis = yaw + face * np.pi / 2
            u = np.array([np.cos(axis), np.sin(axis)])
            ends = cube[:2] + reach * u, cube[:2] - reach * u
            cost = sum(np.linalg.norm(p - self.pusher.rest_tips[f, :2])
                       for p, f in zip(ends, (a, b), strict=True))
            cost += 10.0 * (max(np.linalg.norm(p) for p in ends) > self.s.reachable)
            if cost < best[0]:
                best = (float(cost), (a, b), float(axis))
        return best

    def __call__(self, obs: np.ndarray, t: int) -> np.ndarray:
        s = self.s
        cube = self._take(obs, "camera_observation/object_position")
        tips = self._take(obs, "robot_observation/fingertip_position").reshape(3, 3)
        vel = self._take(obs, "robot_observation/fingertip_velocity").reshape(3, 3)
        q = self._take(obs, "robot_observation/position")
        goal = self.pusher.task_goal(obs[None])[0]
        if self.phase == "place":
            x, y, z, w = self._take(obs, "camera_observation/object_orientation")
            yaw = float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
            _, self.pair, self.axis = self._pinch(cube, yaw)  # the last one placed is kept
            if np.linalg.norm(cube[:2]) < s.place_radius or t >= s.place_steps:
                self.phase, self.since = "approach", t
            else:
                return self.pusher(obs)
        a, b = self.pair
        u = np.array([np.cos(self.axis), np.sin(self.axis)])
        side = {a: u, b: -u}
        target = self.pusher.rest_targets.copy()  # the third finger rests
        force = np.zeros((3, 3))
        contact_z = cube[2] - s.below
        if self.phase == "approach":
            arrived = True
            for f in (a, b):
                out = cube[:2] + side[f] * (CUBE_HALF_WIDTH + TIP_RADIUS + s.approach_out)
                over = np.linalg.norm(tips[f, :2] - out) <= 0.01
                target[f] = [*out, contact_z if over else cube[2] + 0.04]
                arrived &= bool(np.linalg.norm(tips[f, :2] - out) < 0.012
                                and abs(tips[f, 2] - contact_z) < 0.008)
            if arrived:
                self.phase, self.since = "squeeze", t
        if self.phase == "squeeze" and t - self.since > s.settle:
            self.phase, self.heights = "lift", tips[:, 2].copy()
        if self.phase in ("squeeze", "lift"):
            if self.phase == "lift":  # each tip's own target rises, the pair kept level
                top = goal[2] - s.below + (self.heights - self.heights[[a, b]].mean())
                self.heights = np.minimum(self.heights + s.rate, top)
            carry = np.zeros(2)
            if self.phase == "lift" and cube[2] > s.carry_above:
                to_goal = goal[:2] - cube[:2]
                carry = s.carry * to_goal / max(np.linalg.norm(to_goal), 0.02) / 2
            for f in (a, b):
                inside = cube[:2] + side[f] * (CUBE_HALF_WIDTH + TIP_RADIUS - s.depth)
                squeeze = s.kp * (inside - tips[f, :2])
                squeeze *= min(1.0, s.squeeze_max / max(np.linalg.norm(squeeze), 1e-9))
                height = contact_z if self.phase == "squeeze" else self.heights[f]
                lift = np.clip(s.lift_kp * (height - tips[f, 2]), -s.vmax, s.vmax)
                force[f] = [*(squeeze + carry), lift]
                target[f] = tips[f]  # the forces above only
        spring = 150.0 * (target - tips)
        spring *= np.minimum(1.0, 0.8 / np.maximum(np.linalg.norm(spring, axis=-1,
                                                                  keepdims=True), 1e-9))
        torques = self.model.torques(q[None], (spring + force - s.kd * vel)[None])[0]
        self.saturated = int((np.abs(torques) >= TORQUE_LIMIT).sum())
        return np.clip(torques, -TORQUE_LIMIT, TORQUE_LIMIT)


class _PushTo(CubeController):
    """The board's push controller, carrying the cube to the arena's centre on the table."""

    def task_goal(self, obs: np.ndarray) -> np.ndarray:
        return super()._goal(obs)

    def _goal(self, obs: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.array([0.0, 0.0, CUBE_HALF_WIDTH]), (obs.shape[0], 3))


def tilt_degrees(orientation: np.ndarray) -> float:
    """How far the cube is rolled or pitched off resting flat on a face, in degrees: the
    angle between the world's vertical and the nearest of the cube's three axes."""
    x, y, z, w = orientation
    axes_z = np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])
    return float(np.degrees(np.arccos(np.clip(np.abs(axes_z).max(), 0.0, 1.0))))


def run_episode(env, layout, settings: PinchSettings, seed: int, every: int = 0) -> dict:
    """One episode of the pinch from ``seed``; every ``every`` steps a trace line (0: none)."""
    controller = PinchLift(layout, settings)
    obs, _ = env.reset(seed=seed)
    goal = controller.pusher.task_goal(obs[None])[0]
    highest, successes, total, placed = 0.0, 0, 0.0, None
    for t in range(1500):
        obs, reward, terminated, truncated, info = env.step(controller(obs, t))
        cube = layout.take(obs, "camera_observation/object_position")
        tilt = tilt_degrees(layout.take(obs, "camera_observation/object_orientation"))
        if placed is None and controller.phase != "place":
            placed = {"step": t, "off_centre_m": round(float(np.linalg.norm(cube[:2])), 3)}
        highest, total = max(highest, float(cube[2])), total + reward
        successes += bool(info.get("success"))
        if every and t % every == 0:
            tips = layout.take(obs, "robot_observation/fingertip_position").reshape(3, 3)
            print(f"step {t:4d}  {controller.phase:8s} cube {np.round(cube, 3)}  tilt "
                  f"{tilt:4.1f} deg  tips z {np.round(tips[:, 2], 3)}  pinch "
                  f"{controller.pair}  saturated joints {controller.saturated}  "
                  f"reward {reward:.3f}")
        if terminated or truncated:
            break
    return {"seed": seed, "goal_z": round(float(goal[2]), 3), "highest_z": round(highest, 3),
            "final_z": round(float(cube[2]), 3), "final_tilt_deg": round(tilt, 1),
            "placed": placed, "return": round(total), "success_steps": successes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("settings", nargs="?", default="{}", help="PinchSettings fields as JSON")
    parser.add_argument("--seed", type=int, default=7_000_004)
    parser.add_argument("--episodes", type=int, default=1,
                        help="episodes from --seed on, one summary line each (more than 1: "
                             "no trace)")
    parser.add_argument("--every", type=int, default=100)
    args = parser.parse_args()
    given = json.loads(args.settings)
    unknown = set(given) - {f.name for f in fields(PinchSettings)}
    if unknown:
        raise SystemExit(f"unknown settings {sorted(unknown)}")
    register_trifinger_envs()
    env = gym.make("mbbench/TriFingerLift-v0")
    layout = env.unwrapped.layout
    settings = replace(PinchSettings(), **given)
    every = args.every if args.episodes == 1 else 0
    for seed in range(args.seed, args.seed + args.episodes):
        print(json.dumps(run_episode(env, layout, settings, seed, every)), flush=True)
    env.close()


if __name__ == "__main__":
    main()
