"""The generation stages on their own: rollouts, tier selection, zoo and manifest checks."""

from __future__ import annotations

import json
import pickle

import gymnasium as gym
import numpy as np
import pytest

from mbbench import storage
from mbbench.errors import MbbenchError
from mbbench.generate import manifest
from mbbench.generate.pipeline import Generation, generate, generation_tasks
from mbbench.generate.rollout import SUCCESS_STEPS, run_episodes
from mbbench.generate.selection import (
    SLOTS,
    Checkpoint,
    format_selection,
    past_warm_up,
    select_policies,
    tier_check,
)
from mbbench.generate.zoo import selection_from_zoo
from mbbench.tasks import TASKS, Task, get_task

HOPPER = get_task("hopper")


def linear_policy(seed=0):
    weights = np.random.default_rng(seed).normal(size=(11, 3)) * 0.3
    return lambda obs: np.tanh(np.asarray(obs) @ weights)


@pytest.mark.slow
def test_rollouts_keep_whole_episodes_in_seed_order_until_the_budget():
    out = run_episodes(HOPPER, linear_policy(), first_seed=7, sigma=0.2, n_envs=4,
                       budget_transitions=600)
    data = out.data
    lengths = data.episode_lengths
    assert data.n_transitions >= 600 > data.n_transitions - lengths[-1]
    np.testing.assert_array_equal(out.episode_seeds, 7 + np.arange(data.n_episodes))
    # every episode ends with a termination or a truncation, and only there
    ends = data.terminations | data.truncations
    assert ends[data.episode_starts[1:] - 1].all() and ends.sum() == data.n_episodes
    # consecutive states inside episodes, actions inside the box
    inner = np.ones(data.n_transitions, bool)
    inner[data.episode_starts[1:] - 1] = False
    np.testing.assert_array_equal(data.next_observations[inner],
                                  data.observations[np.flatnonzero(inner) + 1])
    assert data.actions.min() >= -1 and data.actions.max() <= 1


@pytest.mark.slow
def test_an_episode_depends_only_on_its_seed():
    """Same seeds with another number of envs and a later start give the same episodes."""
    policy = linear_policy(1)
    a = run_episodes(HOPPER, policy, first_seed=3, sigma=0.2, n_envs=4, n_episodes=6)
    b = run_episodes(HOPPER, policy, first_seed=3, sigma=0.2, n_envs=2, n_episodes=6)
    c = run_episodes(HOPPER, policy, first_seed=4, sigma=0.2, n_envs=3, n_episodes=5)
    assert a.data.sha256() == b.data.sha256()
    np.testing.assert_array_equal(a.data.observations[a.data.episode_starts[1]:],
                                  c.data.observations)
    noiseless = run_episodes(HOPPER, policy, first_seed=3, sigma=0.0, n_envs=2, n_episodes=6)
    assert noiseless.data.sha256() != a.data.sha256()


class _GoalAfterSeedSteps(gym.Env):
    """40-step episodes whose goal holds from step ``seed % 30`` on, so ``40 - seed % 30`` of
    them succeed: more than ``SUCCESS_STEPS`` exactly when ``seed % 30 < 15``."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.goal_from = 0, seed % 30
        return np.zeros(1, np.float32), {"success": False}

    def step(self, action):
        self.t += 1
        return (np.zeros(1, np.float32), 0.0, False, False,
                {"success": self.t > self.goal_from})


def test_rollouts_record_each_episodes_success_beside_the_data():
    if "mbbench-test/Goal-v0" not in gym.registry:
        gym.register("mbbench-test/Goal-v0", entry_point=_GoalAfterSeedSteps,
                     max_episode_steps=40)
    task = Task("goal", "mbbench-test/Goal-v0", "locomotion", None, None, "test")
    out = run_episodes(task, lambda obs: np.zeros((len(obs), 1)), first_seed=8, sigma=0.0,
                       n_envs=3, n_episodes=12)
    seeds = 8 + np.arange(12)
    assert SUCCESS_STEPS == 25  # so the episodes with seed % 30 < 15 succeed
    np.testing.assert_array_equal(out.episode_success, seeds % 30 < 15)
    assert out.success_rate == pytest.approx(np.mean(seeds % 30 < 15))
    assert run_episodes(HOPPER, linear_policy(), first_seed=0, sigma=0.0, n_envs=2,
                        n_episodes=2).success_rate is None  # Hopper reports no success


def test_rollout_needs_exactly_one_budget():
    with pytest.raises(MbbenchError, match="exactly one"):
        run_episodes(HOPPER, linear_policy(), first_seed=0, sigma=0.1, n_envs=2)
    with pytest.raises(MbbenchError, match=">= 1"):
        run_episodes(HOPPER, linear_policy(), first_seed=0, sigma=0.1, n_envs=2, n_episodes=0)


def learning_curves(finals=(1000, 980, 700, 690, 400, 380), steps=10, seed=0):
    """Checkpoints of six seeds whose returns rise linearly from 0 to their final return."""
    rng = np.random.default_rng(seed)
    return [Checkpoint(s, k * 100, final * k / steps + rng.normal(0, 1), 5.0, f"w{s}-{k}",
                       f"sha{s}-{k}")
            for s, final in enumerate(finals) for k in range(steps + 1)]


def test_selection_meets_the_tier_bands_on_learning_curves():
    # seeds are shuffled so that the best ones are not simply the first
    checkpoints = learning_curves(finals=(700, 1000, 380, 690, 980, 400))
    selection = select_policies(checkpoints, "hopper", "PPO", floor=0.0)
    policies = selection["policies"]
    assert [p["tier"] for p in policies] == list(SLOTS)
    assert len({p["seed"] for p in policies}) == 6
    assert {p["seed"] for p in policies[:2]} == {1, 4}  # the experts: the best two seeds
    for p in policies:
        low, high = {"expert": (0.85, 1.01), "intermediate": (0.55, 0.70),
                     "weak": (0.25, 0.40)}[p["tier"]]
        assert low <= p["fraction"] <= high, p
    assert selection["tiers_met"] and selection["tiers_separated"]
    table = format_selection(selection)
    assert table.count("\n") == 7 and "tiers met, clearly apart" in table


def test_selection_reports_unmet_tiers_instead_of_failing():
    flat = [Checkpoint(s, k, 10.0 + s * 0.01, 1.0, "w", "sha") for s in range(6) for k in (0, 1)]
    selection = select_policies(flat, "door", "PPO")
    assert not selection["tiers_met"]
    assert "NOT met" in format_selection(selection)


def test_tier_check_orders_and_gaps_the_tiers():
    check = tier_check({"expert": [9.0, 10.0], "intermediate": [6.0, 7.0], "weak": [1.0, 2.0]},
                       span=10.0)
    assert check == {"ordered": True, "apart": True, "gaps": [0.2, 0.4]}
    close = tier_check({"expert": [7.2, 10.0], "intermediate": [6.0, 7.0], "weak": [1.0, 2.0]},
                       span=10.0)
    assert close["ordered"] and not close["apart"] and close["gaps"][0] == pytest.approx(0.02)
    inverted = tier_check({"expert": [5.0, 10.0], "intermediate": [6.0, 7.0],
                           "weak": [1.0, 2.0]}, span=10.0)
    assert not inverted["ordered"] and inverted["gaps"][0] < 0


def test_selection_prefers_tiers_that_are_clearly_apart():
    """Nearest the targets, the intermediates would be 0.67 and 0.62, 0.03 below a 0.70 expert;
    the selection takes 0.62 and 0.56 instead, apart from the experts by 0.08."""
    fractions = (1.0, 0.70, 0.67, 0.62, 0.56, 0.32, 0.30)
    checkpoints = [Checkpoint(s, step, f * 1000.0 if step else 0.0, 1.0, f"w{s}{step}",
                              f"sha{s}{step}") for s, f in enumerate(fractions) for step in (0, 1)]
    selection = select_policies(checkpoints, "hopper", "PPO", floor=0.0)
    assert sorted(p["seed"] for p in selection["policies"][2:4]) == [3, 4]
    assert selection["tiers_apart"] and selection["tier_gaps"][0] == pytest.approx(0.08)


def test_the_untrained_checkpoint_is_never_selected():
    """Ant: the untrained network stands still and outscores trained policies that fall."""
    curves = [c if c.step else Checkpoint(c.seed, 0, 625.0, 1.0, c.weights, c.sha256)
              for c in learning_curves()]
    selection = select_policies(curves, "ant", "PPO", floor=0.0)
    assert all(p["step"] > 0 for p in selection["policies"])
    assert selection["scale"]["best"] == pytest.approx(1000, abs=5)
    only_untrained = [c for c in curves if c.seed != 3 or c.step == 0]
    with pytest.raises(MbbenchError, match="seeds 3 have no trained checkpoint"):
        select_policies(only_untrained, "ant", "PPO")


def test_checkpoints_of_the_warm_up_are_never_selected():
    """SAC's first checkpoint after step 0 (Ant: 10k steps, learning_starts 10k) is the
    untrained network again; it goes, step 0 stays to stand for it."""
    curves = learning_curves()
    kept = past_warm_up(curves, learning_starts=100)  # checkpoints every 100 steps
    assert sorted({c.step for c in kept}) == [0, *range(200, 1001, 100)]
    assert len(kept) == len(curves) - 6  # one per seed
    assert past_warm_up(curves, 0) == curves
    assert get_task("ant").recipe("standard").learning_starts == 10_000
    assert HOPPER.recipe("standard").learning_starts == 0


def test_spare_seeds_let_the_selection_fill_every_band():
    """Walker2d trains eight seeds: the six that fit the tiers are kept, the misfits left out."""
    finals = (1000, 980, 450, 440, 430, 400, 700, 690)  # seeds 2-5 plateau below the band
    six = select_policies(learning_curves(finals[:6]), "walker2d", "PPO", floor=0.0)
    eight = select_policies(learning_curves(finals), "walker2d", "PPO", floor=0.0)
    assert not six["tiers_met"] and eight["tiers_met"]
    seeds = [p["seed"] for p in eight["policies"]]
    assert len(set(seeds)) == 6 and sorted(seeds[2:4]) == [6, 7]  # the spares are intermediates


def test_tier_floor_is_the_reference_or_the_untrained_return():
    """Runs whose every checkpoint scores far above the random reference (Ant's cautious PPO:
    standing or walking, 990-1,700) are graded from the untrained return where the task says
    so (Hammer); the others use the reference, or the worst checkpoint where there is none."""
    import dataclasses

    from mbbench.generate.selection import tier_floor

    standing = [Checkpoint(c.seed, c.step, 990.0 + c.seed + c.return_mean, 1.0, c.weights,
                           c.sha256)
                for c in learning_curves(finals=(710, 690, 500, 490, 300, 290))]
    untrained_task = get_task("hammer")
    floor = tier_floor(untrained_task, standing)
    assert floor[0] == pytest.approx(992.5, abs=2)
    assert floor[1] == "untrained networks (mean step-0 return)"
    assert tier_floor(HOPPER, standing) == (HOPPER.ref_random, "task reference (random policy)")
    assert tier_floor(get_task("ant"), standing) == (-325.6, "task reference (random policy)")
    assert tier_floor(get_task("humanoid"), standing) == (None, "worst evaluated checkpoint")
    on_reference = select_policies(standing, "ant", "PPO", floor=-325.6)
    on_untrained = select_policies(standing, "ant", "PPO", *tier_floor(untrained_task, standing))
    assert not on_reference["tiers_met"] and on_untrained["tiers_met"]
    assert on_untrained["scale"]["floor_source"].startswith("untrained")
    with pytest.raises(MbbenchError, match="no step-0 checkpoint"):
        tier_floor(dataclasses.replace(HOPPER, tier_floor="untrained"),
                   [c for c in standing if c.step])


def test_selection_needs_six_seeds():
    with pytest.raises(MbbenchError, match="needs 6 trained seeds, found 5"):
        select_policies(learning_curves()[:55], "hopper", "PPO")


def test_generation_rejects_bad_tasks_presets_and_stages(tmp_path):
    with pytest.raises(MbbenchError, match="unknown task 'hoper'"):
        generation_tasks("hoper")
    with pytest.raises(MbbenchError, match="built on the fly"):
        generation_tasks("toy")
    assert "toy" not in generation_tasks("all") and len(generation_tasks("all")) == 10
    # "all" means the tasks that have the preset: TriFinger has no smoke, only it has pair
    assert "trifinger-push" not in generation_tasks("all", "smoke")
    assert generation_tasks("all", "pair") == ["trifinger-push", "trifinger-lift"]
    with pytest.raises(MbbenchError, match="unknown preset 'big'"):
        Generation(["hopper"], "big", workdir=tmp_path)
    with pytest.raises(MbbenchError, match="unknown stage 'cook'"):
        Generation(["hopper"], "smoke", stage="cook", workdir=tmp_path)


def test_an_env_that_fails_to_build_stops_before_any_work(tmp_path, monkeypatch, datasets_root):
    monkeypatch.setitem(TASKS, "broken", Task("broken", "NoSuchEnv-v9", "locomotion", None,
                                              None, "test", HOPPER.recipes))
    storage.save_dataset(_tiny_dataset(), "mbbench/hopper/smoke-mixed-v0")
    before = storage.load_dataset("mbbench/hopper/smoke-mixed-v0").sha256()
    with pytest.raises(MbbenchError, match="cannot build the environment 'NoSuchEnv-v9' of "
                                           "task 'broken'"):
        generate(Generation(["broken"], "smoke", workdir=tmp_path, progress=False))
    assert not (tmp_path / "smoke" / "broken").exists()
    assert storage.load_dataset("mbbench/hopper/smoke-mixed-v0").sha256() == before


def test_stages_out_of_order_say_what_to_run_first(tmp_path):
    gen = Generation(["hopper"], "smoke", stage="select", workdir=tmp_path, progress=False)
    with pytest.raises(MbbenchError, match="seed 0 has not finished training.*--stage train"):
        generate(gen, report=lambda _: None)
    gen = Generation(["hopper"], "smoke", stage="collect", workdir=tmp_path, progress=False)
    with pytest.raises(MbbenchError, match="no selection.*--stage select"):
        generate(gen, report=lambda _: None)


def _tiny_dataset():
    from mbbench.data import Trajectories
    from tests.conftest import make_arrays

    arrays = make_arrays(lengths=(3, 4), obs_dim=11, act_dim=3)
    arrays["next_observations"] = np.roll(arrays["observations"], -1, axis=0)  # consecutive
    return Trajectories(**arrays)


def test_zoo_errors_name_the_missing_or_tampered_file(tmp_path):
    with pytest.raises(MbbenchError, match="zoo manifest missing"):
        selection_from_zoo(tmp_path, "hopper", "smoke")
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(MbbenchError, match="not an mbbench zoo manifest"):
        selection_from_zoo(tmp_path, "hopper", "smoke")
    (tmp_path / "manifest.json").write_text("{broken")
    with pytest.raises(MbbenchError, match="not valid JSON"):
        selection_from_zoo(tmp_path, "hopper", "smoke")


def test_manifest_verify_reports_ok_mismatch_missing_and_unreadable(datasets_root):
    data = _tiny_dataset()
    for name in ("ok", "changed", "corrupt"):
        storage.save_dataset(data, f"user/t/{name}-v0")
    entries = {f"user/t/{name}-v0": {"sha256": data.sha256()}
               for name in ("ok", "changed", "corrupt", "absent")}
    entries["user/t/changed-v0"] = {"sha256": "0" * 64}
    manifest.update_manifest(entries)
    for h5 in (datasets_root / "user/t/corrupt-v0/data").glob("*.hdf5"):
        h5.write_bytes(b"not hdf5")
    rows = {r["id"]: r["status"] for r in manifest.verify()}
    assert rows == {"user/t/ok-v0": "ok", "user/t/changed-v0": "mismatch",
                    "user/t/corrupt-v0": "unreadable", "user/t/absent-v0": "missing"}
    with pytest.raises(MbbenchError, match="not in the manifest: user/t/nope-v0"):
        manifest.verify(ids=["user/t/nope-v0"])


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["SAC", "TD3"])
def test_the_paper_preset_algorithms_train_checkpoint_and_export(algorithm, tmp_path,
                                                                  override_recipe):
    """The off-policy path (replay buffer in the resume files, tanh-scaled actors), tiny budget."""
    from mbbench.generate.policy_io import load_policy
    from mbbench.generate.train import TrainJob, train_seed

    override_recipe("hopper", "paper", algorithm=algorithm, train_steps=200,
                    checkpoint_every=100, eval_episodes=1,
                    hyperparameters=(("learning_starts", 100),))
    record = train_seed(TrainJob("hopper", "paper", 0, str(tmp_path)))
    assert record["done"] and record["algorithm"] == algorithm
    assert [c["step"] for c in record["checkpoints"]][0] == 0
    assert record["checkpoints"][-1]["step"] >= 200 and len(record["checkpoints"]) >= 3
    assert (tmp_path / "resume" / "replay.pkl").is_file()
    policy = load_policy(tmp_path / record["checkpoints"][-1]["weights"])
    assert policy.config["output"] == "scale" and policy.config["algorithm"] == algorithm


@pytest.mark.slow
def test_normalised_training_resumes_with_its_observation_statistics(tmp_path, monkeypatch,
                                                                       override_recipe):
    """VecNormalize recipes (Walker2d, Adroit): the running statistics are saved with the resume
    files and carried on after an interruption, and every checkpoint's policy holds the
    statistics of its own step."""
    import torch

    from mbbench.generate import train
    from mbbench.generate.train import TrainJob, train_seed

    recipe = override_recipe("hopper", "smoke", eval_episodes=1, vecnormalize=True)
    evaluate, calls = train.evaluate_policy, []

    def interrupted_at_the_third_checkpoint(*args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return evaluate(*args)

    monkeypatch.setattr(train, "evaluate_policy", interrupted_at_the_third_checkpoint)
    with pytest.raises(KeyboardInterrupt):
        train_seed(TrainJob("hopper", "smoke", 0, str(tmp_path)))
    first = json.loads((tmp_path / "progress.json").read_text())
    assert [c["step"] for c in first["checkpoints"]] == [0, 1024] and not first["done"]
    assert (tmp_path / "resume" / "vecnormalize.pkl").is_file()

    record = train_seed(TrainJob("hopper", "smoke", 0, str(tmp_path)))
    assert record["done"] and record["resumed_at"] == [1024]
    assert record["checkpoints"][:2] == first["checkpoints"]

    for checkpoint in record["checkpoints"]:
        config = json.loads((tmp_path / (checkpoint["weights"] + ".json")).read_text())
        assert config["obs_normalisation"] is True
    # the statistics went on from the saved ones: they count every step of both runs (a
    # restart would count only the 3,072 steps after the interruption)
    with open(tmp_path / "resume" / "vecnormalize.pkl", "rb") as handle:
        statistics = pickle.load(handle)  # our own local resume file, written just above
    assert statistics.obs_rms.count >= recipe.train_steps
    exported = torch.load(tmp_path / (record["checkpoints"][-1]["weights"] + ".pt"),
                          weights_only=True)
    np.testing.assert_allclose(exported["obs_mean"].numpy(), statistics.obs_rms.mean)


def test_collected_tiers_are_measured_on_the_data(toy):
    from mbbench.generate.mix import collected_tiers, format_collected_tiers
    data = toy
    means = data.summary()["mean_return_per_label"]
    ranked = sorted(means, key=means.get, reverse=True)  # labels from best to worst
    policies = [{"label": int(label), "tier": tier}
                for label, tier in zip(ranked, SLOTS, strict=True)]
    low, high = min(means.values()), max(means.values())
    selection = {"policies": policies, "scale": {"floor": low, "best": high}}
    held = collected_tiers(data, selection)
    assert held["ordered"] and held["mean_return_per_label"] == pytest.approx(means)
    swapped = [dict(p, tier={"expert": "weak", "weak": "expert"}.get(p["tier"], p["tier"]))
               for p in policies]
    broken = collected_tiers(data, {**selection, "policies": swapped})
    assert not broken["ordered"]
    assert format_collected_tiers(broken).startswith("WARNING: the tiers DO NOT HOLD")


def test_a_reselection_replaces_the_tasks_policies_in_the_zoo(tmp_path):
    from mbbench.generate.zoo import export_to_zoo, read_zoo

    def selection(steps):
        policies = []
        for label, step in enumerate(steps):
            weights = tmp_path / "train" / f"step-{step}"
            weights.parent.mkdir(exist_ok=True)
            for suffix in (".pt", ".json"):
                weights.with_suffix(suffix).write_text(str(step))
            policies.append({"label": label, "tier": "expert", "seed": label, "step": step,
                             "policy_id": f"hopper-ppo-seed{label}-step{step}",
                             "weights": str(weights), "sha256": "x"})
        return {"policies": policies, "tiers_met": True}

    zoo = tmp_path / "zoo"
    export_to_zoo(selection([10, 20]), "hopper", "standard", "PPO", zoo)
    export_to_zoo(selection([10, 30]), "hopper", "standard", "PPO", zoo)
    files = sorted(p.name for p in (zoo / "hopper").iterdir())
    assert files == ["hopper-ppo-seed0-step10.json", "hopper-ppo-seed0-step10.pt",
                     "hopper-ppo-seed1-step30.json", "hopper-ppo-seed1-step30.pt"]
    assert [p["step"] for p in read_zoo(zoo)["policies"]] == [10, 30]


@pytest.mark.slow
def test_a_lengthened_recipe_continues_the_finished_training(tmp_path, override_recipe):
    """A recipe whose budget grew (Hammer: 240k -> 1M) goes on from the short run's resume
    files instead of reusing it; a budget shorter than the training is refused."""
    from mbbench.generate.train import TrainJob, train_seed

    override_recipe("hopper", "smoke", eval_episodes=1, train_steps=2048)
    short = train_seed(TrainJob("hopper", "smoke", 0, str(tmp_path)))
    assert short["done"] and short["checkpoints"][-1]["step"] == 2048
    override_recipe("hopper", "smoke", eval_episodes=1, train_steps=4096)
    longer = train_seed(TrainJob("hopper", "smoke", 0, str(tmp_path)))
    assert longer["done"] and longer["resumed_at"] == [2048]
    assert longer["checkpoints"][:len(short["checkpoints"])] == short["checkpoints"]
    assert longer["checkpoints"][-1]["step"] == 4096 and longer["train_steps"] == 4096
    override_recipe("hopper", "smoke", eval_episodes=1, train_steps=1024)
    with pytest.raises(MbbenchError, match="trained for 4,096 steps, but the recipe asks for 1,"):
        train_seed(TrainJob("hopper", "smoke", 0, str(tmp_path)))


@pytest.mark.slow
def test_a_cut_off_training_without_its_resume_files_starts_afresh(tmp_path, override_recipe):
    """A seed folder that arrives without ``resume/`` (it is never committed) cannot continue
    its curve: a partial record is retrained from step 0 with one curve, not two; a finished
    record whose budget grew is refused."""
    import shutil

    from mbbench.generate.train import PROGRESS, TrainJob, train_seed

    override_recipe("hopper", "smoke", eval_episodes=1, train_steps=2048)
    full = train_seed(TrainJob("hopper", "smoke", 0, str(tmp_path)))
    cut = {**full, "done": False, "checkpoints": full["checkpoints"][:2]}
    (tmp_path / PROGRESS).write_text(json.dumps(cut))
    shutil.rmtree(tmp_path / "resume")
    again = train_seed(TrainJob("hopper", "smoke", 0, str(tmp_path)))
    steps = [c["step"] for c in again["checkpoints"]]
    assert again["done"] and again["resumed_at"] == []
    assert steps == [c["step"] for c in full["checkpoints"]]
    shutil.rmtree(tmp_path / "resume")
    override_recipe("hopper", "smoke", eval_episodes=1, train_steps=4096)
    with pytest.raises(MbbenchError, match="resume/ is missing, so the training cannot continue"):
        train_seed(TrainJob("hopper", "smoke", 0, str(tmp_path)))


def test_dataset_metadata_names_the_algorithm_that_trained_its_policies():
    from mbbench.generate.mix import _metadata

    policies = [{"label": i, "tier": "expert", "policy_id": f"p{i}"} for i in range(6)]
    fresh = _metadata("ant", "standard", {"policies": policies})
    assert fresh["algorithm"].startswith("SB3 SAC"), "a fresh selection: the recipe's algorithm"
    zoo = _metadata("ant", "standard", {"policies": [{**p, "algorithm": "PPO"} for p in policies]})
    assert zoo["algorithm"].startswith("SB3 PPO"), "policies from a zoo: their own algorithm"
