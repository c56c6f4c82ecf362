import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch

from mbbench.errors import MbbenchError
from mbbench.generate.policy_io import export_sb3_policy, file_sha256, load_policy


def _model(algorithm):
    import stable_baselines3 as sb3

    env = gym.make("Pendulum-v1")
    kwargs = {"seed": 0, "device": "cpu"}
    if algorithm == "PPO":
        model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, **kwargs)
    else:
        model = getattr(sb3, algorithm)("MlpPolicy", env, learning_starts=32, batch_size=32,
                                        **kwargs)
    model.learn(128)
    return model, env


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["PPO", "SAC", "TD3"])
def test_exported_policy_reproduces_sb3_deterministic_actions(tmp_path, algorithm):
    model, env = _model(algorithm)
    sha = export_sb3_policy(model, tmp_path / "policy", extra={"seed": 0})
    assert sha == file_sha256(tmp_path / "policy.pt")
    policy = load_policy(tmp_path / "policy")
    obs = np.stack([env.observation_space.sample() for _ in range(64)])
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(policy(obs), expected, atol=1e-5)
    assert policy.config["algorithm"] == algorithm and policy.config["seed"] == 0


@pytest.mark.slow
def test_exported_policy_applies_the_vecnormalize_observation_statistics(tmp_path):
    """A policy trained behind VecNormalize acts on raw observations once exported."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=2, seed=0), clip_obs=1.5)
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0,
                    device="cpu")
    model.learn(256)
    assert not np.allclose(env.obs_rms.mean, 0.0)  # the statistics moved away from identity
    export_sb3_policy(model, tmp_path / "policy", obs_rms=env.obs_rms, epsilon=env.epsilon,
                      clip_obs=env.clip_obs)
    policy = load_policy(tmp_path / "policy")
    raw = np.stack([env.observation_space.sample() * 3 for _ in range(64)])  # some get clipped
    expected, _ = model.predict(env.normalize_obs(raw), deterministic=True)
    np.testing.assert_allclose(policy(raw), expected, atol=1e-5)
    assert policy.config["obs_normalisation"] is True
    assert not np.allclose(policy(raw), model.predict(raw, deterministic=True)[0], atol=1e-3)


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_pickled_weights_are_refused(tmp_path):
    model, _ = _model("PPO")
    export_sb3_policy(model, tmp_path / "policy")

    class Payload:
        def __reduce__(self):
            return (print, ("pwned",))

    with open(tmp_path / "policy.pt", "wb") as handle:
        pickle.dump({"layers.0.weight": Payload()}, handle)
    with pytest.raises(MbbenchError, match="not a weights-only tensor file"):
        load_policy(tmp_path / "policy")


def test_missing_or_foreign_files(tmp_path):
    with pytest.raises(MbbenchError, match="policy file missing"):
        load_policy(tmp_path / "none")
    (tmp_path / "p.json").write_text('{"format": "other"}')
    torch.save({}, tmp_path / "p.pt")
    with pytest.raises(MbbenchError, match="expected mbbench-policy-v1"):
        load_policy(tmp_path / "p")
