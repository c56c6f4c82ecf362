"""A squeeze-then-raise grasp on TriFinger Lift: the controller variants docs/generation.md
reports ("Lift: no controller lifts the cube yet"), kept so that the next attempt starts from
them. None lifts the cube to a goal yet.

Against the board's controller (:class:`mbbench.generate.trifinger_controller.CubeController`)
the grasp changes four things:

* the contacts sit on the cube's faces, read from its yaw (three faces, or two opposite ones for
  a two-finger pinch), not 120 degrees apart around it;
* the fingertips come down ``below`` under the cube's centre height before they press, and stay
  engaged anywhere on the faces once the cube is off the table;
* a pressing fingertip's target is ``depth`` inside the cube, with no vertical spring: the
  vertical force is ``up`` plus a weak pull (``kz``) toward the centre height, or, with
  ``friction_share``, that share of what the tip's sensed normal force holds at friction 0.5;
* no carry toward the goal's position until the cube is ``carry_above`` up.

Run (one episode traced; every field of GraspSettings and ControllerParams as JSON):
    python perf/trifinger_lift_grasp.py '{"grip": 1.0, "max_force": 0.8, "up": 0.5,
        "fingers": "02", "min_contacts": 2}' --seed 7000004
"""

from __future__ import annotations

import argparse
import itertools
import json
from dataclasses import dataclass, fields

import gymnasium as gym
import numpy as np

from mbbench.generate.trifinger_controller import (
    CUBE_HALF_WIDTH,
    REACHABLE_RADIUS,
    TIP_RADIUS,
    ControllerParams,
    CubeController,
)
from mbbench.generate.trifinger_env import register_trifinger_envs

#: the fingertip sensor's reading with no contact, and the force it saturates at (N);
#: trifinger_simulation reports force / saturation + offset
SENSOR_OFFSET, SENSOR_SATURATION = 0.05, 5.0
FRICTION = 0.5  # Bullet's product of the finger's and the cube's lateral friction


@dataclass(frozen=True)
class GraspSettings:
    depth: float = 0.02  # how far inside the cube a pressing fingertip aims, m
    up: float = 0.4  # upward force of a pressing fingertip, N
    kz: float = 10.0  # pull toward the cube's centre height, N/m
    below: float = 0.008  # how far under the centre height the tips come down, m
    band: float = 0.2  # engaged within this share of the half width of that height
    friction_share: float = 0.0  # > 0: up = min(up, share * FRICTION * sensed normal force)
    carry_above: float = 0.045  # cube height from which the grasp carries toward the goal, m
    carry_step: float = 0.0  # how far toward the goal a pressing target leads, m


class LiftGrasp(CubeController):
    """The board's controller with the grasp above (a diagnostic, not a zoo policy)."""

    def __init__(self, params: ControllerParams, layout, grasp: GraspSettings) -> None:
        super().__init__(params, layout)
        self.grasp = grasp
        self._yaw = np.zeros(1)
        fingers = int(self.active.sum())
        self._face_sets = [c for c in itertools.permutations(range(4), fingers)
                           if fingers == 3 or (c[0] - c[1]) % 2 == 0]  # a pinch: opposite

    def contact_directions(self, cube: np.ndarray, goal: np.ndarray) -> np.ndarray:
        faces = self._yaw[:, None] + np.deg2rad([0.0, 90.0, 180.0, 270.0])[None]
        fingers = np.flatnonzero(self.active)
        reach = CUBE_HALF_WIDTH + self.params.approach
        costs = []
        for face_set in self._face_sets:
            angles = faces[:, list(face_set)]
            points = cube[:, None, :2] + reach * np.stack([np.cos(angles), np.sin(angles)], -1)
            cost = np.linalg.norm(points - self.rest_tips[None, fingers, :2], axis=-1).sum(-1)
            costs.append(cost + (np.linalg.norm(points, axis=-1).max(-1) > REACHABLE_RADIUS))
        pick = np.argmin(np.stack(costs, axis=1), axis=1)
        angles = np.broadcast_to(self.finger_angles, (cube.shape[0], 3)).copy()
        angles[:, fingers] = faces[np.arange(cube.shape[0])[:, None],
                                   np.array(self._face_sets)[pick]]
        return np.stack([np.cos(angles), np.sin(angles)], axis=-1)

    def plan(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = self.grasp
        x, y, z, w = self.layout.take(obs, "camera_observation/object_orientation").T
        self._yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        target, feedforward = super().plan(obs)
        cube = self.layout.take(obs, "camera_observation/object_position").astype(np.float64)
        goal = self._goal(obs).astype(np.float64)
        tips = self.layout.take(obs, "robot_observation/fingertip_position").reshape(-1, 3, 3)
        centre_z = cube[:, None, 2]
        low = centre_z - g.below  # come down under the centre height, not to it
        target[..., 2] = np.where(np.isclose(target[..., 2], centre_z), low, target[..., 2])
        directions = self.contact_directions(cube, goal)
        from_centre = tips[..., :2] - cube[:, None, :2]
        lifted = centre_z > CUBE_HALF_WIDTH + 0.0035
        beside = CUBE_HALF_WIDTH + 1.5 * self.params.approach
        near = (((from_centre * directions).sum(-1) > 0.5 * CUBE_HALF_WIDTH)
                & (np.linalg.norm(from_centre, axis=-1) < beside)
                & (np.abs(tips[..., 2] - low) < np.where(lifted, 1.0, g.band) * CUBE_HALF_WIDTH)
                & self.active)
        pressing = near & (near.sum(axis=1) >= self.params.min_contacts)[:, None]
        self.last_contacts = pressing
        inside = cube[:, None, :2] + directions * (CUBE_HALF_WIDTH + TIP_RADIUS - g.depth)
        to_goal = goal[:, None, :2] - cube[:, None, :2]
        distance = np.linalg.norm(to_goal, axis=-1, keepdims=True)
        lead = np.minimum(distance, g.carry_step) * (centre_z[..., None] > g.carry_above)
        inside = inside + to_goal / np.maximum(distance, 1e-9) * lead
        pressed = np.concatenate([inside, tips[..., 2:3]], axis=-1)  # no vertical spring
        target[pressing] = pressed[pressing]
        up = np.full(pressing.shape, g.up)
        if g.friction_share:
            reading = self.layout.take(obs, "robot_observation/fingertip_force").reshape(-1, 3)
            normal = np.clip(reading - SENSOR_OFFSET, 0, None) * SENSOR_SATURATION
            up = np.minimum(up, g.friction_share * FRICTION * normal)
        feedforward[..., 2] = np.where(pressing, up + g.kz * (centre_z - tips[..., 2]), 0.0)
        return target, feedforward


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("settings", help="GraspSettings and ControllerParams fields as JSON")
    parser.add_argument("--seed", type=int, default=7_000_004)
    parser.add_argument("--every", type=int, default=100)
    args = parser.parse_args()
    settings = json.loads(args.settings)
    grasp_names = {f.name for f in fields(GraspSettings)}
    grasp = GraspSettings(**{k: v for k, v in settings.items() if k in grasp_names})
    params = ControllerParams(**{"carry": 0.0, "kd": 1.0, "min_contacts": 3,
                                 **{k: v for k, v in settings.items() if k not in grasp_names}})
    register_trifinger_envs()
    env = gym.make("mbbench/TriFingerLift-v0")
    layout = env.unwrapped.layout
    controller = LiftGrasp(params, layout, grasp)
    obs, _ = env.reset(seed=args.seed)
    goal = controller._goal(obs[None])[0]
    highest = 0.0
    for t in range(1500):
        obs, reward, terminated, truncated, _ = env.step(controller(obs))
        cube = layout.take(obs, "camera_observation/object_position")
        highest = max(highest, float(cube[2]))
        if t % args.every == 0:
            reading = layout.take(obs, "robot_observation/fingertip_force")
            normal = np.clip(reading - SENSOR_OFFSET, 0, None) * SENSOR_SATURATION
            print(f"step {t:4d}  cube z {cube[2]:.3f}  pressing "
                  f"{controller.last_contacts.astype(int).ravel()}  normal force N "
                  f"{np.round(normal, 2)}")
        if terminated or truncated:
            break
    print(f"cube highest {highest:.3f} m (at rest {CUBE_HALF_WIDTH}), goal {np.round(goal, 3)}")
    env.close()


if __name__ == "__main__":
    main()
