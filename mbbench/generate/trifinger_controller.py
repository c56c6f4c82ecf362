"""Scripted TriFinger behaviour policies: fingertip impedance control with gravity compensation.

RL from scratch does not learn TriFinger within reach of a 2-core CPU (SAC ran at ~10 steps/s,
PPO stayed at the untouched-cube return after 38k steps), so the TriFinger behaviours are
controllers, each a parameter file. Every torque is

    tau = clip(g(q) + sum_i J_i(q)^T (spring_i + feedforward_i - kd v_i), +-0.397 Nm)

with ``g`` the gravity torques and ``J_i`` the fingertip Jacobians of pinocchio's model of the
TriFingerPro, and ``spring_i = kp (x*_i - x_i)`` clipped to ``max_force`` in length (so a far
target does not saturate the joints and bend the path). Positions ``x_i``, velocities ``v_i``,
the cube and the goal are all read from the flat observation: the policy is Markov, its targets
a funnel with no phase variable. A fingertip away from its contact goes over a point
``approach`` outside it, then down beside the cube; once ``min_contacts`` fingertips are at
their contacts, each holds its point of the cube's surface and adds a grip force toward the
cube's centre and a carry force toward the goal (fading within ``reach`` of it).

The behaviours differ in how they act, not only how well: the grasp (``surround``: contacts
120 degrees apart, turned to lie nearest the fingers' workspaces; ``push``: all three on the
cube's far side from the goal), the gains, the forces (grip and carry: how hard and how fast),
the lift (Lift's carry rises to a share ``lift`` of the goal's height), a force noise of their
own (``force_noise``, N per axis, from a seeded generator, so a collection is still fixed by
its seeds) and which fingers take part (``fingers``: a two-finger grasp pinches the cube from
opposite sides, or pushes with two contacts, while the third finger holds its rest pose, or
a point ``rest_lift`` above and ``rest_reach`` out from it, all episode, so its joints and
torques tell the behaviours apart wherever the cube is: held out or folded up, a resting
finger's mean torques differ by up to 0.1 Nm a joint and vary by under 0.002 Nm between
episodes, measured in docs/generation.md's fifth screen). Lift's goal
orientation is not controlled: the grasp carries the cube's position.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from mbbench.atomic import read_json, write_json_atomic
from mbbench.errors import MbbenchError
from mbbench.generate.trifinger_env import ObservationLayout, goal_position

FORMAT = "mbbench-controller-v1"
CUBE_HALF_WIDTH = 0.0325
#: Radius of the fingertip's sphere, m: a fingertip touching a face has its centre this far out.
TIP_RADIUS = 0.0095
#: Joint angles of the fingers' rest pose (SimTriFingerCubeEnv's initial position).
REST_JOINTS = np.array([0.0, 0.9, -2.0] * 3)
GRASPS = ("surround", "push")
#: Approach points farther than this from the arena's centre are in or by its wall, m.
REACHABLE_RADIUS = 0.16
#: The fingers' torque limit (trifingerpro_limits.robot_torque), Nm.
TORQUE_LIMIT = 0.397


@dataclass(frozen=True)
class ControllerParams:
    """Every number that decides one scripted behaviour (stored as its zoo parameter file)."""

    grasp: str = "surround"  # one of GRASPS
    kp: float = 150.0  # fingertip stiffness, N/m
    kd: float = 0.6  # fingertip damping, N s/m (above ~2 the 20 ms hold goes unstable)
    grip: float = 0.2  # force of each contact toward the cube's centre, N
    carry: float = 1.5  # force of each contact toward the goal, N (fading within `reach`)
    reach: float = 0.03  # distance to the goal under which the carry force fades, m
    approach: float = 0.02  # height above and distance outside the contact of the approach, m
    lift: float = 1.0  # share of the goal's height the grasp carries the cube to (Lift)
    min_contacts: int = 2  # fingertips at the cube before the grasp presses and carries
    max_force: float = 0.8  # longest spring force per fingertip, N
    force_noise: float = 0.0  # std of the behaviour's own Gaussian force noise, N
    noise_seed: int = 0  # seed of that noise
    turn: float = 0.0  # rotation of the contact layout about the cube, degrees
    fingers: str = "012"  # the fingers that take part; the others hold their rest pose
    rest_lift: float = 0.0  # height above its rest position a resting finger is held at, m
    rest_reach: float = 0.0  # and how far out from it, along the finger's own direction, m

    def __post_init__(self) -> None:
        if self.grasp not in GRASPS:
            raise MbbenchError(f"controller grasp must be one of {GRASPS}, got {self.grasp!r}")
        if (not isinstance(self.fingers, str) or len(set(self.fingers)) != len(self.fingers)
                or not set(self.fingers) <= set("012") or len(self.fingers) < 2):
            raise MbbenchError("controller fingers must be two or three distinct fingers of "
                               f"'012', got {self.fingers!r}")
        if self.min_contacts > len(self.fingers):
            raise MbbenchError(f"controller min_contacts {self.min_contacts} exceeds the "
                               f"{len(self.fingers)} fingers taking part ({self.fingers!r})")
        for name in ("kp", "kd", "grip", "carry", "reach", "approach", "max_force",
                     "force_noise", "rest_lift"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise MbbenchError(f"controller {name} must be finite and >= 0, "
                                   f"got {getattr(self, name)}")
        for name in ("turn", "rest_reach"):
            if not np.isfinite(getattr(self, name)):
                raise MbbenchError(f"controller {name} must be finite, got {getattr(self, name)}")


def write_params(params: ControllerParams, path: str | Path, extra: dict | None = None) -> None:
    """The parameter file: ``{"format": FORMAT, "params": {...}, **extra}``."""
    write_json_atomic(Path(path), {"format": FORMAT, "params": asdict(params), **(extra or {})})


def write_controller(params: ControllerParams, path: str | Path, layout: ObservationLayout,
                     extra: dict | None = None) -> None:
    """A zoo controller: the parameters plus what the policy needs to read an observation (the
    flat layout, and whether the goal is Lift's keypoints), so loading needs no simulator."""
    where = {key: [piece.start, piece.stop] for key, piece in layout.slices.items()}
    write_params(params, path, {"observation_layout": where, "observation_size": layout.size,
                                "lift_task": layout.lift_task, **(extra or {})})


def _read(path: Path) -> dict:
    return read_json(path, expect_format=FORMAT, kind="controller parameter file")


def read_params(path: str | Path) -> ControllerParams:
    """A controller's parameters from its zoo file, with unknown keys named in the error."""
    doc = _read(Path(path))
    known = {f.name for f in fields(ControllerParams)}
    unknown = set(doc.get("params", {})) - known
    if unknown:
        raise MbbenchError(f"{path}: unknown controller parameters {sorted(unknown)}")
    return ControllerParams(**doc["params"])


class _FingerModel:
    """Pinocchio's TriFingerPro: gravity torques and fingertip Jacobians at joint angles q."""

    def __init__(self) -> None:
        import pinocchio
        import robot_properties_fingers
        from trifinger_simulation import finger_types_data

        urdf = (Path(robot_properties_fingers.__file__).parent / "urdf"
                / finger_types_data.get_finger_urdf("trifingerpro"))
        self._pin = pinocchio
        self.model = pinocchio.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        self.tips = [self.model.getFrameId(f"finger_tip_link_{a}") for a in (0, 120, 240)]

    def gravity_and_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """g(q) [9] and the stacked fingertip Jacobians [3 fingers, 3, 9] (world-aligned)."""
        pin = self._pin
        q = np.asarray(q, dtype=np.float64)
        gravity = np.array(pin.computeGeneralizedGravity(self.model, self.data, q))
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        jac = np.stack([pin.getFrameJacobian(self.model, self.data, f,
                                             pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
                        for f in self.tips])
        return gravity, jac

    def torques(self, q: np.ndarray, force: np.ndarray) -> np.ndarray:
        """[n, 9] unclipped joint torques ``g(q) + sum_i J_i(q)^T force_i`` for joint angles
        ``q`` [n, 9] and fingertip forces ``force`` [n, 3 fingers, 3] (pinocchio evaluates
        one configuration at a time)."""
        out = np.empty((q.shape[0], 9))
        for row in range(q.shape[0]):
            gravity, jac = self.gravity_and_jacobians(q[row])
            out[row] = gravity + np.einsum("fij,fi->j", jac, force[row])
        return out

    def tip_positions(self, q: np.ndarray) -> np.ndarray:
        self._pin.framesForwardKinematics(self.model, self.data, np.asarray(q, np.float64))
        return np.stack([np.array(self.data.oMf[f].translation) for f in self.tips])


class CubeController:
    """A batched Markov policy ``obs [n, d] -> torques [n, 9]`` for one TriFinger task."""

    def __init__(self, params: ControllerParams, layout: ObservationLayout) -> None:
        self.params = params
        self.layout = layout
        self.lift_task = layout.lift_task
        self.model = _FingerModel()
        self.rest_tips = self.model.tip_positions(REST_JOINTS)
        #: each finger's direction from the arena's centre
        self.finger_angles = np.arctan2(self.rest_tips[:, 1], self.rest_tips[:, 0])
        directions = np.stack([np.cos(self.finger_angles), np.sin(self.finger_angles)], axis=1)
        #: where each finger rests when it takes no part: fixed for the behaviour
        self.rest_targets = self.rest_tips + np.array([0.0, 0.0, params.rest_lift])
        self.rest_targets[:, :2] += params.rest_reach * directions
        self.active = np.isin(np.arange(3), [int(f) for f in params.fingers])
        self._rng = np.random.default_rng(params.noise_seed)

    def _goal(self, obs: np.ndarray) -> np.ndarray:
        return goal_position(obs, self.layout)

    def contact_directions(self, cube: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """[n, 3 fingers, 2]: unit xy directions from the cube's centre to each contact (a
        resting finger's is its own direction, unused)."""
        if not self.active.all():
            angles = self._pair_angles(cube, goal)
        elif self.params.grasp == "surround":  # 120 degrees apart, turned to be reachable
            angles = self._surround_angles(cube)
        else:  # push: all three on the far side from the goal, 40 degrees apart
            away = np.arctan2(cube[:, 1] - goal[:, 1], cube[:, 0] - goal[:, 0])
            angles = self._assign_nearest(away[:, None] + np.deg2rad([-40.0, 0.0, 40.0]))
        angles = angles + np.deg2rad(self.params.turn)  # the behaviour's own layout
        return np.stack([np.cos(angles), np.sin(angles)], axis=-1)

    def _surround_angles(self, cube: np.ndarray) -> np.ndarray:
        """Contact angles 120 degrees apart, the fingers in their own circular order, turned
        (in steps of 5 degrees) to put the contacts nearest the fingertips' rest positions:
        the middle of each finger's workspace (its first joint spans only -0.33 to 1 rad)."""
        turns = np.deg2rad(np.arange(0.0, 360.0, 5.0))  # [m]
        angles = self.finger_angles[None, :] + turns[:, None]  # [m, 3]
        reach = CUBE_HALF_WIDTH + self.params.approach
        points = cube[:, None, None, :2] + reach * np.stack(
            [np.cos(angles), np.sin(angles)], axis=-1)[None]  # [n, m, 3, 2]
        cost = np.linalg.norm(points - self.rest_tips[None, None, :, :2], axis=-1).sum(-1)
        walled = np.linalg.norm(points, axis=-1).max(axis=-1) > REACHABLE_RADIUS
        return angles[(cost + walled).argmin(axis=1)]

    def _pair_angles(self, cube: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """[n, 3] contact angles of a two-finger grasp: ``surround`` pinches the cube from
        opposite sides (the pair turned, in steps of 5 degrees, to put the contacts nearest
        the two fingertips' rest positions, off the wall); ``push`` puts both on the far side
        from the goal, 40 degrees apart, each finger on its nearer one."""
        pair = np.flatnonzero(self.active)
        angles = np.broadcast_to(self.finger_angles, (cube.shape[0], 3)).copy()
        if self.params.grasp == "surround":
            turns = np.deg2rad(np.arange(0.0, 360.0, 5.0))[:, None] + np.array([0.0, np.pi])
            reach = CUBE_HALF_WIDTH + self.params.approach
            points = cube[:, None, None, :2] + reach * np.stack(
                [np.cos(turns), np.sin(turns)], axis=-1)[None]  # [n, m, 2, 2]
            cost = np.linalg.norm(points - self.rest_tips[None, None, pair, :2], axis=-1).sum(-1)
            walled = np.linalg.norm(points, axis=-1).max(axis=-1) > REACHABLE_RADIUS
            angles[:, pair] = turns[(cost + walled).argmin(axis=1)]
        else:
            away = np.arctan2(cube[:, 1] - goal[:, 1], cube[:, 0] - goal[:, 0])
            options = away[:, None, None] + np.deg2rad([[-20.0, 20.0], [20.0, -20.0]])[None]
            gap = np.angle(np.exp(1j * (options - self.finger_angles[pair])))  # [n, 2, 2]
            best = np.abs(gap).sum(axis=-1).argmin(axis=1)
            angles[:, pair] = options[np.arange(cube.shape[0]), best]
        return angles

    def _assign_nearest(self, angles: np.ndarray) -> np.ndarray:
        """Give each finger the contact angle closest to its own side (of the 6 orderings)."""
        orders = np.array(list(itertools.permutations(range(3))))  # [6, 3]
        candidates = angles[:, orders]  # [n, 6, 3]
        gap = np.angle(np.exp(1j * (candidates - self.finger_angles[None, None, :])))
        best = np.abs(gap).sum(axis=-1).argmin(axis=1)
        return candidates[np.arange(angles.shape[0]), best]

    def plan(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """[n, 3, 3] fingertip targets and [n, 3, 3] feed-forward forces (the funnel in the
        module docstring): a fingertip at its contact while enough others are at theirs holds
        the cube's surface point and adds the grip (toward the centre) and carry forces."""
        p = self.params
        tips = self.layout.take(obs, "robot_observation/fingertip_position").reshape(-1, 3, 3)
        cube = self.layout.take(obs, "camera_observation/object_position").astype(np.float64)
        goal = self._goal(obs).astype(np.float64)
        directions = self.contact_directions(cube, goal)  # [n, 3, 2]
        centre = cube[:, None, :2]
        outside = centre + directions * (CUBE_HALF_WIDTH + p.approach)
        cube_z = np.broadcast_to(cube[:, None, 2], tips.shape[:2])
        # at the cube: beside it (not on top), low, and on the contact's side
        from_centre = tips[..., :2] - centre
        side = (from_centre * directions).sum(axis=-1)
        at_cube = ((side > 0.5 * CUBE_HALF_WIDTH)
                   & (np.linalg.norm(from_centre, axis=-1) < CUBE_HALF_WIDTH + 1.5 * p.approach)
                   & (tips[..., 2] < cube_z + 0.5 * CUBE_HALF_WIDTH)
                   & self.active)
        # elsewhere: over the approach point first, then down beside the cube
        over = np.linalg.norm(tips[..., :2] - outside, axis=-1) < 0.75 * p.approach
        height = np.where(over | at_cube, cube_z, cube_z + CUBE_HALF_WIDTH + p.approach)
        target = np.concatenate([outside, height[..., None]], axis=-1)
        engaged = at_cube.sum(axis=1) >= p.min_contacts
        pressing = at_cube & engaged[:, None]
        surface = np.concatenate([centre + directions * (CUBE_HALF_WIDTH + TIP_RADIUS),
                                  cube_z[..., None]], -1)
        target[pressing] = surface[pressing]
        inward = np.concatenate([-directions, np.zeros(directions.shape[:-1] + (1,))], -1)
        offset = goal - cube
        if self.lift_task:
            offset[:, 2] = p.lift * goal[:, 2] + (1 - p.lift) * CUBE_HALF_WIDTH - cube[:, 2]
        else:
            offset[:, 2] = 0.0
        distance = np.linalg.norm(offset, axis=1, keepdims=True)
        # full carry force from `reach` away, fading to none at the goal
        carry = p.carry * offset / np.maximum(distance, p.reach)
        feedforward = p.grip * inward + carry[:, None, :]
        feedforward[~pressing] = 0.0
        target[:, ~self.active] = self.rest_targets[~self.active]  # a resting finger stays put
        self.last_contacts = pressing  # [n, 3], for diagnostics and tests
        return target, feedforward

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        single = obs.ndim == 1
        obs = np.atleast_2d(obs)
        if obs.shape[-1] != self.layout.size:
            raise MbbenchError(f"controller expects observations of {self.layout.size} values "
                               f"(its task's flat layout), got {obs.shape[-1]}")
        p = self.params
        q = self.layout.take(obs, "robot_observation/position")
        tips = self.layout.take(obs, "robot_observation/fingertip_position").reshape(-1, 3, 3)
        tip_vel = self.layout.take(obs, "robot_observation/fingertip_velocity").reshape(-1, 3, 3)
        target, feedforward = self.plan(obs)
        spring = p.kp * (target - tips)  # [n, 3, 3], clipped in length so that a far target
        # does not saturate the joints and bend the fingertip's path
        length = np.linalg.norm(spring, axis=-1, keepdims=True)
        spring *= np.minimum(1.0, p.max_force / np.maximum(length, 1e-9))
        force = spring + feedforward - p.kd * tip_vel
        if p.force_noise:
            force = force + self._rng.normal(0.0, p.force_noise, size=force.shape)
        torques = np.clip(self.model.torques(q, force), -TORQUE_LIMIT, TORQUE_LIMIT)
        return torques[0] if single else torques


def is_controller_file(path: str | Path) -> bool:
    """Whether ``path`` (a .json) is a controller parameter file rather than a network's."""
    try:
        return json.loads(Path(path).read_text()).get("format") == FORMAT
    except (OSError, json.JSONDecodeError, AttributeError):
        return False


def load_controller(path: str | Path) -> CubeController:
    """The policy of a file written by :func:`write_controller`."""
    path = Path(path)
    doc = _read(path)
    missing = [k for k in ("observation_layout", "observation_size", "lift_task") if k not in doc]
    if missing:
        raise MbbenchError(f"{path}: a controller file needs {', '.join(missing)} "
                           "(written by write_controller)")
    layout = ObservationLayout({k: slice(*v) for k, v in doc["observation_layout"].items()},
                               int(doc["observation_size"]))
    if bool(doc["lift_task"]) != layout.lift_task:
        raise MbbenchError(f"{path}: lift_task {doc['lift_task']} disagrees with its observation "
                           "layout's goal keys")
    return CubeController(read_params(path), layout)
