"""A force-balanced grasp for TriFinger Lift: two fingertips on one face, the third on the
opposite face, each pressing with the normal force that cancels the others'. It does not lift
the cube yet (docs/generation.md, "Lift: no controller lifts the cube yet"); kept so that the
next attempt starts from it.

Why balanced: the earlier grasps (``perf/trifinger_lift_grasp.py``) put three fingertips on
three faces. Two of those faces are opposite and the third is adjacent, so the third
fingertip's normal force is cancelled only by the friction of the other two, which spends
their friction on holding the cube level and leaves less to carry its weight; in every trace
one fingertip slid up its face. Here the two fingertips of one face press with half the force
of the lone one, the lift is shared in proportion to each tip's normal force, and a PD loop on
the cube's height sets it. Every normal force is commanded directly (no spring along the
normal), weak springs hold the tangential position.

What it does: the cube is first pushed to the arena's centre by the board's push controller
(from the start poses it is often out of one finger's reach). The layout is chosen so that the
lone fingertip's face faces its own finger's base (one of the 12 layouts is always within 15
degrees of that), and kept from the fingertips' positions once all three are at the cube. The
trace on seed 7,000,004: the push to the centre works, the grasp engages, but one fingertip of
the pair never touches its face: that finger's lower link rests on the cube's upper edge
(``pybullet.getContactPoints``), because the pair's fingers reach their face 60 degrees off
its normal. The cube rises to 0.045-0.047 m at most. The next step is an approach that keeps
the pair's links clear of the cube's edges (a higher approach, then in along the normal).

Run (one episode traced; every BalancedSettings field as JSON):
    python perf/trifinger_lift_balanced.py '{"grip": 1.6}' --seed 7000004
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
    TIP_RADIUS,
    TORQUE_LIMIT,
    ControllerParams,
    CubeController,
)
from mbbench.generate.trifinger_env import register_trifinger_envs

CUBE_WEIGHT = 0.094 * 9.81  # N
FRICTION = 0.5  # Bullet's product of the finger's and the cube's lateral friction


@dataclass(frozen=True)
class BalancedSettings:
    grip: float = 1.6  # the lone fingertip's normal force, N (each of the pair: half)
    spread: float = 0.016  # the pair's offset from the face's centre, along the face, m
    below: float = 0.006  # how far under the cube's centre height the tips press, m
    approach: float = 0.02  # height above and distance outside a contact of its approach, m
    kp: float = 150.0  # stiffness of the approach and of the held tangential position, N/m
    kd: float = 0.6  # fingertip damping, N s/m
    max_force: float = 0.8  # longest spring force, N
    hold_kp: float = 40.0  # tangential / vertical spring while pressing, N/m
    lift_kp: float = 20.0  # cube height loop: N of lift per m under the goal's height
    lift_kd: float = 1.0  # and N per m/s of the fingertips' mean vertical velocity
    friction_use: float = 0.7  # most of the friction the lift may use
    carry_kp: float = 5.0  # N toward the goal's xy per m, shared by the tips, once lifted
    carry_max: float = 0.2  # N
    lifted: float = 0.04  # cube height from which it carries toward the goal's xy, m
    centre_radius: float = 0.015  # pushed to within this of the arena's centre first, m
    lone: int = -1  # the finger alone on its face (-1: the layout nearest the rest poses)


class BalancedLift(CubeController):
    """Two fingertips on one face and one on the opposite face (a diagnostic, not a zoo
    policy)."""

    def __init__(self, layout, settings: BalancedSettings) -> None:
        super().__init__(ControllerParams(kp=settings.kp, kd=settings.kd, grip=0.3, carry=1.5,
                                          max_force=settings.max_force), layout)
        self._to_centre = False
        self.s = settings
        self.last_contacts = np.zeros((1, 3), bool)

    def _layout_of(self, cube: np.ndarray, yaw: np.ndarray, tips: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """[n, 3, 2] outward face normals, [n, 3, 2] contact points in xy and [n, 3] which
        finger is the lone one, for the assignment nearest the fingers' rest positions."""
        n = cube.shape[0]
        reach = CUBE_HALF_WIDTH + TIP_RADIUS
        best_cost = np.full(n, np.inf)
        normals = np.zeros((n, 3, 2))
        points = np.zeros((n, 3, 2))
        alone = np.zeros((n, 3), bool)
        lones = range(3) if self.s.lone < 0 else [self.s.lone]
        for lone, face in itertools.product(lones, range(4)):
            angle = yaw + face * np.pi / 2
            normal = np.stack([np.cos(angle), np.sin(angle)], -1)  # lone finger's face
            tangent = np.stack([-normal[:, 1], normal[:, 0]], -1)
            pair = [f for f in range(3) if f != lone]
            for order in (pair, pair[::-1]):
                nrm = np.zeros((n, 3, 2))
                pts = np.zeros((n, 3, 2))
                nrm[:, lone], pts[:, lone] = normal, cube[:, :2] + reach * normal
                for sign, finger in zip((1.0, -1.0), order, strict=True):
                    nrm[:, finger] = -normal
                    pts[:, finger] = (cube[:, :2] - reach * normal
                                      + sign * self.s.spread * tangent)
                # the lone fingertip's face should face its own finger's base: then the pair's
                # face faces between the other two, and every contact is in reach (of the 12
                # layouts one is always within 15 degrees of that)
                cost = np.abs(np.angle(np.exp(1j * (angle - self.finger_angles[lone]))))
                cost = cost + 1e-3 * np.linalg.norm(pts - self.rest_tips[None, :, :2],
                                                    axis=-1).sum(-1)
                if tips is not None:  # all three at the cube: keep the layout they are in
                    gathered = (np.linalg.norm(tips[..., :2] - cube[:, None, :2], axis=-1)
                                < CUBE_HALF_WIDTH + TIP_RADIUS + self.s.approach + 0.01).all(1)
                    fit = np.linalg.norm(tips[..., :2] - pts - self.s.approach / 2 * nrm,
                                         axis=-1).sum(-1)
                    cost = cost + gathered * 100.0 * fit
                better = cost < best_cost
                best_cost = np.where(better, cost, best_cost)
                normals[better], points[better] = nrm[better], pts[better]
                alone[better] = np.arange(3) == lone
        return normals, points, alone

    def _goal(self, obs: np.ndarray) -> np.ndarray:
        goal = super()._goal(obs)
        if self._to_centre:  # the first phase's goal: the arena's centre, on the table
            goal = np.broadcast_to(np.array([0.0, 0.0, CUBE_HALF_WIDTH]), goal.shape)
        return goal

    def plan(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First push the cube to the arena's centre (the board's push controller), where
        every finger reaches every face; there, the balanced grasp."""
        s = self.s
        cube = self.layout.take(obs, "camera_observation/object_position")
        off = (np.linalg.norm(cube[:, :2], axis=1) > s.centre_radius) & (
            cube[:, 2] < CUBE_HALF_WIDTH + 0.0035)
        self._to_centre = True
        pushed = CubeController.plan(self, obs)
        pushed_contacts = self.last_contacts
        self._to_centre = False
        target, feedforward = self.grasp_plan(obs)
        target[off], feedforward[off] = pushed[0][off], pushed[1][off]
        self._pressing_hold[0][off] = False
        self.last_contacts = np.where(off[:, None], pushed_contacts, self.last_contacts)
        self.pushing = off
        return target, feedforward

    def grasp_plan(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self.s
        x, y, z, w = self.layout.take(obs, "camera_observation/object_orientation").T
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        cube = self.layout.take(obs, "camera_observation/object_position").astype(np.float64)
        goal = self._goal(obs).astype(np.float64)
        tips = self.layout.take(obs, "robot_observation/fingertip_position").reshape(-1, 3, 3)
        tip_vel = self.layout.take(obs, "robot_observation/fingertip_velocity").reshape(-1, 3, 3)
        normals, points, alone = self._layout_of(cube, yaw, tips)
        cube_z = cube[:, None, 2]
        low = cube_z - s.below
        outside = points + s.approach * normals
        from_centre = tips[..., :2] - cube[:, None, :2]
        side = (from_centre * normals).sum(-1)
        lifted = cube[:, 2] > CUBE_HALF_WIDTH + 0.0035
        outer = CUBE_HALF_WIDTH + TIP_RADIUS + s.approach + 0.008  # a tip at its approach point
        at_cube = ((side > 0.5 * CUBE_HALF_WIDTH) & (side < outer)
                   & (np.abs(tips[..., 2] - low) < np.where(lifted[:, None], 1.0, 0.25)
                      * CUBE_HALF_WIDTH))
        over = np.linalg.norm(tips[..., :2] - outside, axis=-1) < s.approach
        height = np.where(over | at_cube, low, cube_z + CUBE_HALF_WIDTH + s.approach)
        target = np.concatenate([outside, height[..., None]], -1)
        pressing = at_cube & (at_cube.sum(1) == 3)[:, None]
        self.last_contacts = pressing
        feedforward = np.zeros_like(target)
        # pressing: the normal forces cancel (lone grip, pair grip / 2 each)
        normal_force = s.grip * np.where(alone, 1.0, 0.5)  # [n, 3]
        inward = -normals * normal_force[..., None]
        goal_z = goal[:, 2]
        lift = (CUBE_WEIGHT + s.lift_kp * (goal_z - cube[:, 2])
                - s.lift_kd * tip_vel[..., 2].mean(1))
        lift = np.clip(lift, 0.0, s.friction_use * FRICTION * normal_force.sum(1))
        up = lift[:, None] * normal_force / normal_force.sum(1, keepdims=True)
        to_goal = goal[:, :2] - cube[:, :2]
        carry = np.clip(s.carry_kp * to_goal, -s.carry_max, s.carry_max) * (
            cube[:, 2] > s.lifted)[:, None] / 3
        pressed_ff = np.concatenate([inward + carry[:, None], up[..., None]], -1)
        feedforward[pressing] = pressed_ff[pressing]
        # while pressing, hold the tangential position and the height weakly (the normal
        # direction is force only): the spring's normal part is removed
        hold = np.concatenate([points, low[..., None].repeat(3, 1)], -1)
        self._pressing_hold = (pressing, hold, normals)
        return target, feedforward

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        s = self.s
        q = self.layout.take(obs, "robot_observation/position")
        tips = self.layout.take(obs, "robot_observation/fingertip_position").reshape(-1, 3, 3)
        tip_vel = self.layout.take(obs, "robot_observation/fingertip_velocity").reshape(-1, 3, 3)
        target, feedforward = self.plan(obs)
        spring = s.kp * (target - tips)
        length = np.linalg.norm(spring, axis=-1, keepdims=True)
        spring *= np.minimum(1.0, s.max_force / np.maximum(length, 1e-9))
        pressing, hold, normals = self._pressing_hold
        held = s.hold_kp * (hold - tips)
        held[..., 2] = 0.0  # the lift loop sets the vertical force
        n3 = np.concatenate([normals, np.zeros(normals.shape[:-1] + (1,))], -1)
        held -= (held * n3).sum(-1, keepdims=True) * n3
        spring[pressing] = held[pressing]
        force = spring + feedforward - s.kd * tip_vel
        torques = self.model.torques(q, force)
        self.saturated = np.abs(torques) >= TORQUE_LIMIT
        return np.clip(torques, -TORQUE_LIMIT, TORQUE_LIMIT)[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("settings", nargs="?", default="{}",
                        help="BalancedSettings fields as JSON")
    parser.add_argument("--seed", type=int, default=7_000_004)
    parser.add_argument("--every", type=int, default=100)
    args = parser.parse_args()
    known = {f.name for f in fields(BalancedSettings)}
    given = json.loads(args.settings)
    unknown = set(given) - known
    if unknown:
        raise SystemExit(f"unknown settings {sorted(unknown)}")
    register_trifinger_envs()
    env = gym.make("mbbench/TriFingerLift-v0")
    layout = env.unwrapped.layout
    controller = BalancedLift(layout, BalancedSettings(**given))
    obs, _ = env.reset(seed=args.seed)
    goal = controller._goal(obs[None])[0]
    highest, successes = 0.0, 0
    for t in range(1500):
        obs, reward, terminated, truncated, info = env.step(controller(obs))
        cube = layout.take(obs, "camera_observation/object_position")
        highest = max(highest, float(cube[2]))
        successes += bool(info.get("success"))
        if t % args.every == 0:
            print(f"step {t:4d}  cube {np.round(cube, 3)}  pressing "
                  f"{controller.last_contacts.astype(int).ravel()}  pushing "
                  f"{int(controller.pushing[0])}  saturated joints "
                  f"{int(controller.saturated.sum())}  reward {reward:.3f}")
        if terminated or truncated:
            break
    print(f"cube highest {highest:.3f} m (at rest {CUBE_HALF_WIDTH}), goal {np.round(goal, 3)}, "
          f"success steps {successes}")
    env.close()


if __name__ == "__main__":
    main()
