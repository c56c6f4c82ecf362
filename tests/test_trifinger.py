"""TriFinger in simulation: the seeded flat env and the scripted impedance controllers."""

from __future__ import annotations

import numpy as np
import pytest

from mbbench.errors import MbbenchError
from mbbench.generate.trifinger_controller import (
    TORQUE_LIMIT,
    ControllerParams,
    CubeController,
    read_params,
    write_params,
)

pytest.importorskip("trifinger_rl_datasets", reason="the trifinger extra is not installed")

from mbbench.generate.trifinger_env import TriFingerCubeEnv  # noqa: E402


@pytest.fixture(scope="module")
def push() -> TriFingerCubeEnv:
    env = TriFingerCubeEnv(difficulty=1, episode_length=750)
    yield env
    env.close()


def _rollout(env: TriFingerCubeEnv, seed: int, steps: int, policy) -> tuple[np.ndarray, list]:
    obs, _ = env.reset(seed=seed)
    observations, successes = [obs], []
    for _ in range(steps):
        obs, _, _, _, info = env.step(policy(obs))
        observations.append(obs)
        successes.append(info["success"])
    return np.stack(observations), successes


def test_the_same_seed_gives_the_same_bytes_and_leaves_the_global_generator_alone(push):
    np.random.seed(123)  # noqa: NPY002 (the simulator's own generator is the global one)
    state = np.random.get_state()[1].copy()  # noqa: NPY002
    zero = lambda obs: np.zeros(9)  # noqa: E731
    first, _ = _rollout(push, 7, 5, zero)
    np.testing.assert_array_equal(np.random.get_state()[1], state)  # noqa: NPY002
    again, _ = _rollout(push, 7, 5, zero)
    other, _ = _rollout(push, 8, 5, zero)
    assert first.tobytes() == again.tobytes()
    assert not np.array_equal(first[0], other[0])  # another cube pose and goal


def test_observations_are_flat_as_in_the_real_datasets(push):
    assert push.observation_space.shape == (97,)
    obs, _ = push.reset(seed=0)
    assert obs.shape == (97,) and obs.dtype == np.float32
    cube = push.layout.take(obs, "camera_observation/object_position")
    assert cube.shape == (3,) and abs(cube[2] - 0.0325) < 0.005  # resting on the table
    with pytest.raises(MbbenchError, match="no observation key"):
        push.layout.take(obs, "camera_observation/nothing")


def test_lift_observations_have_the_goal_keypoints():
    env = TriFingerCubeEnv(difficulty=4, episode_length=1500)
    try:
        assert env.observation_space.shape == (139,)
        assert env.layout.slices["desired_goal/object_keypoints"].stop - \
            env.layout.slices["desired_goal/object_keypoints"].start == 24
    finally:
        env.close()


def test_controller_parameters_round_trip_and_bad_ones_are_named(tmp_path):
    params = ControllerParams(grasp="push", kp=120.0, carry=0.9)
    write_params(params, tmp_path / "p.json", {"tier": "weak"})
    assert read_params(tmp_path / "p.json") == params
    with pytest.raises(MbbenchError, match="grasp must be one of"):
        ControllerParams(grasp="pinch")
    with pytest.raises(MbbenchError, match="kd must be finite"):
        ControllerParams(kd=float("nan"))
    with pytest.raises(MbbenchError, match="turn must be finite"):
        ControllerParams(turn=float("inf"))
    with pytest.raises(MbbenchError, match="rest_reach must be finite"):
        ControllerParams(rest_reach=float("nan"))
    for fingers in ("0", "013", "001"):
        with pytest.raises(MbbenchError, match="two or three distinct fingers"):
            ControllerParams(fingers=fingers)
    with pytest.raises(MbbenchError, match="min_contacts 3 exceeds the 2 fingers"):
        ControllerParams(fingers="12", min_contacts=3)
    (tmp_path / "q.json").write_text('{"format": "mbbench-controller-v1", '
                                     '"params": {"kp": 1.0, "speed": 2}}')
    with pytest.raises(MbbenchError, match="unknown controller parameters.*speed"):
        read_params(tmp_path / "q.json")


def test_torques_stay_within_the_limits_and_batch_like_single_rows(push):
    controller = CubeController(ControllerParams(), push.layout)
    obs, _ = push.reset(seed=1)
    batch = np.stack([obs, obs + np.float32(0.01)])
    torques = controller(batch)
    assert torques.shape == (2, 9) and np.abs(torques).max() <= TORQUE_LIMIT
    np.testing.assert_allclose(controller(batch[1]), torques[1])


@pytest.mark.parametrize("grasp", ["surround", "push"])
def test_a_turned_layout_is_the_same_layout_rotated_about_the_cube(push, grasp):
    cube = np.array([[0.02, -0.03, 0.0325]])
    goal = np.array([[-0.05, 0.04, 0.0325]])
    plain = CubeController(ControllerParams(grasp=grasp), push.layout)
    turned = CubeController(ControllerParams(grasp=grasp, turn=30.0), push.layout)
    angle = np.arctan2(*plain.contact_directions(cube, goal)[..., ::-1].T)
    angle_turned = np.arctan2(*turned.contact_directions(cube, goal)[..., ::-1].T)
    np.testing.assert_allclose(np.angle(np.exp(1j * (angle_turned - angle))), np.deg2rad(30.0))


@pytest.mark.parametrize("grasp", ["surround", "push"])
def test_a_two_finger_grasp_rests_its_third_finger(push, grasp):
    """The finger left out holds its rest pose, raised by rest_lift and drawn in toward the
    arena's axis by a negative rest_reach, with no grip or carry force; the pair's contacts are
    opposite (a pinch) or 40 degrees apart on the far side from the goal."""
    controller = CubeController(ControllerParams(grasp=grasp, fingers="02", rest_lift=0.04,
                                                 rest_reach=-0.03),
                                push.layout)
    obs, _ = push.reset(seed=2)
    target, feedforward = controller.plan(obs[None])
    rest = controller.rest_tips[1]
    assert target[0, 1, 2] == pytest.approx(rest[2] + 0.04)
    assert np.linalg.norm(target[0, 1, :2]) == pytest.approx(np.linalg.norm(rest[:2]) - 0.03)
    assert np.cross(target[0, 1, :2], rest[:2]) == pytest.approx(0.0, abs=1e-12)  # radial
    assert not feedforward[0, 1].any() and not controller.last_contacts[0, 1]
    cube = np.array([[0.02, -0.03, 0.0325]])
    goal = np.array([[-0.05, 0.04, 0.0325]])
    first, _, third = controller.contact_directions(cube, goal)[0]
    apart = np.degrees(np.arccos(np.clip(first @ third, -1, 1)))
    assert apart == pytest.approx(180.0 if grasp == "surround" else 40.0)
    if grasp == "push":  # both contacts face away from the goal
        away = (cube - goal)[0, :2]
        assert first @ away > 0 and third @ away > 0


@pytest.mark.slow
def test_the_grasp_carries_the_cube_to_the_goal_and_a_slack_one_does_not(push):
    """Seed 3: the default controller grasps the cube and holds it at the goal; with no carry
    force the same grasp never moves it there."""
    expert = CubeController(ControllerParams(), push.layout)
    _, success = _rollout(push, 3, 400, expert)
    assert sum(success) > 100 and expert.last_contacts.sum() >= 2
    slack = CubeController(ControllerParams(carry=0.0), push.layout)
    _, success = _rollout(push, 3, 400, slack)
    assert sum(success) == 0


def test_the_ids_register_with_their_episode_lengths():
    import gymnasium as gym

    from mbbench.generate.trifinger_env import register_trifinger_envs

    register_trifinger_envs()
    register_trifinger_envs()  # idempotent
    assert gym.spec("mbbench/TriFingerPush-v0").max_episode_steps == 750
    assert gym.spec("mbbench/TriFingerLift-v0").max_episode_steps == 1500


def test_a_scripted_behaviour_rolls_out_the_same_bytes_twice(push):
    """A noisy scripted behaviour is fixed by its seeds: the env's reset and the controller's
    own force noise (a fresh controller starts its noise from ``noise_seed`` again)."""
    def rollout(noise_seed: int) -> np.ndarray:
        policy = CubeController(ControllerParams(force_noise=0.3, noise_seed=noise_seed),
                                push.layout)
        return _rollout(push, 11, 60, policy)[0]

    first = rollout(4)
    assert first.tobytes() == rollout(4).tobytes()
    assert not np.array_equal(first[-1], rollout(5)[-1])  # the noise seed matters


@pytest.mark.slow
def test_a_lift_behaviour_carries_the_cube_under_the_goal_and_does_not_lift_it():
    """trifinger-lift's behaviours are Push's with ``lift`` 0 (tasks.LIFT_RECIPES): seed 1's
    goal is 5.6 cm up; the expert pinch brings the cube under it and keeps it on the table."""
    from mbbench.tasks import get_task

    expert = get_task("trifinger-lift").recipes["pair"].collected[0]
    assert dict(expert.params)["lift"] == 0.0
    env = TriFingerCubeEnv(difficulty=4, episode_length=1500)
    try:
        policy = CubeController(ControllerParams(**dict(expert.params)), env.layout)
        observations, _ = _rollout(env, 1, 500, policy)

        def centre(key: str) -> np.ndarray:
            return env.layout.take(observations, key).reshape(-1, 8, 3).mean(axis=1)

        cube, goal = centre("camera_observation/object_keypoints"), \
            centre("desired_goal/object_keypoints")[0]
        assert goal[2] > 0.05
        assert np.linalg.norm((cube[0] - goal)[:2]) > 0.08
        assert np.linalg.norm((cube[-1] - goal)[:2]) < 0.03
        assert np.abs(cube[:, 2] - 0.0325).max() < 0.01  # never lifted
    finally:
        env.close()
