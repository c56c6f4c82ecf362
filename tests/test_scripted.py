"""Scripted behaviours (TriFinger): controller files through the zoo, and their tiers checked."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.generate.collect import check_policy_file
from mbbench.generate.policy_io import file_sha256, hashed_file, load_policy, policy_files
from mbbench.generate.scripted import scripted_selection
from mbbench.generate.selection import tier_check
from mbbench.generate.trifinger_controller import ControllerParams, CubeController, write_controller
from mbbench.generate.trifinger_env import ObservationLayout
from mbbench.generate.variants import imbalanced_shares, make_imbalanced
from mbbench.generate.zoo import export_to_zoo, selection_from_zoo
from mbbench.tasks import FLOOR_TIER, Behaviour, get_task

LAYOUT = ObservationLayout({"robot_observation/position": slice(0, 9),
                            "camera_observation/object_position": slice(9, 12)}, 12)
SIX = (Behaviour("idle", FLOOR_TIER), Behaviour("a", "expert"), Behaviour("b", "expert"),
       Behaviour("c", "intermediate"), Behaviour("d", "intermediate"),
       Behaviour("e", "weak"), Behaviour("f", "weak"))
PROTOCOL = {"episodes": 24, "first_seed": 2_000_000, "sigma": 0.02}


def _measured(returns: dict[str, float]) -> dict[str, dict]:
    return {name: {"return_mean": value, "return_std": 10.0, "success_rate": value / 1000}
            for name, value in returns.items()}


def _select(returns: dict[str, float], behaviours=SIX) -> dict:
    names = [b.name for b in behaviours]
    return scripted_selection("trifinger-push", behaviours, _measured(returns),
                              {n: f"/zoo/{n}" for n in names}, {n: f"sha-{n}" for n in names},
                              PROTOCOL)


def test_six_scripted_behaviours_are_checked_against_the_tiers_they_were_built_for():
    held = _select({"idle": 100, "a": 500, "b": 470, "c": 350, "d": 340, "e": 230, "f": 220})
    assert [p["tier"] for p in held["policies"]] == ["expert"] * 2 + ["intermediate"] * 2 + [
        "weak"] * 2
    assert [p["label"] for p in held["policies"]] == list(range(6))
    assert held["scale"]["floor"] == 100 and held["scale"]["best"] == 500
    assert held["policies"][2]["fraction"] == pytest.approx(0.625)
    assert held["tiers_met"] and held["tiers_apart"]
    assert held["policies"][0]["success_rate"] == 0.5
    # an "intermediate" that beats an expert: the record says so, nothing is reassigned
    inverted = _select({"idle": 100, "a": 500, "b": 380, "c": 390, "d": 340, "e": 230, "f": 220})
    assert not inverted["tiers_met"] and not inverted["tiers_separated"]
    assert inverted["policies"][3]["controller"] == "d"


def test_a_scripted_recipe_needs_exactly_one_floor():
    with pytest.raises(MbbenchError, match="one floor behaviour"):
        _select({"a": 1.0, "b": 2.0}, (Behaviour("a", "expert"), Behaviour("b", "weak")))
    with pytest.raises(MbbenchError, match="unknown tier 'best'"):
        Behaviour("x", "best")


def test_the_pair_layout_checks_expert_against_weak_and_imbalances_five_to_one():
    pair = (Behaviour("idle", FLOOR_TIER), Behaviour("a", "expert"), Behaviour("e", "weak"))
    held = _select({"idle": 100, "a": 500, "e": 230}, pair)
    assert held["tiers_apart"] and held["tier_gaps"] == [pytest.approx(0.675)]
    assert tier_check({"expert": [1.0], "weak": [0.97]}, 1.0)["apart"] is False
    assert imbalanced_shares(["expert", "weak"]) == (5, 1)
    rng = np.random.default_rng(0)
    lengths = np.full(24, 5)
    data = Trajectories.from_arrays(
        observations=rng.normal(size=(120, 2)).astype(np.float32),
        actions=rng.normal(size=(120, 1)).astype(np.float32), rewards=np.ones(120),
        next_observations=rng.normal(size=(120, 2)).astype(np.float32),
        terminations=np.zeros(120, bool), truncations=np.isin(np.arange(120) % 5, [4]),
        episode_starts=np.concatenate([[0], np.cumsum(lengths)]),
    ).with_labels(np.repeat([0, 1], 12))
    kept = make_imbalanced(data, rng, imbalanced_shares(["expert", "weak"]))
    assert np.bincount(kept.labels).tolist() == [12, 2]  # 12 : 2.4, to within one


def test_a_controller_file_is_its_own_hashed_policy_and_loads_without_a_simulator(tmp_path):
    pytest.importorskip("pinocchio", reason="the trifinger extra is not installed")
    path = tmp_path / "push-noisy.json"
    write_controller(ControllerParams(grasp="push", force_noise=0.3), path, LAYOUT)
    stem = path.with_suffix("")
    assert hashed_file(stem) == path and policy_files(stem) == [path]
    sha = file_sha256(path)
    check_policy_file(stem, sha)
    policy = load_policy(stem)
    assert isinstance(policy, CubeController) and policy.params.grasp == "push"
    assert policy.layout.slices == LAYOUT.slices and not policy.lift_task
    with pytest.raises(MbbenchError, match="expects observations of 12 values"):
        policy(np.zeros(97))
    doc = json.loads(path.read_text())
    doc["params"]["carry"] = 9.0
    path.write_text(json.dumps(doc))
    with pytest.raises(MbbenchError, match="sha256 mismatch"):
        check_policy_file(stem, sha)


def test_controllers_go_through_the_zoo_per_layout(tmp_path):
    work = tmp_path / "work"
    recipes = get_task("trifinger-push").recipes
    for preset in ("standard", "pair"):
        behaviours = recipes[preset].behaviours
        files = {}
        for b in behaviours:
            files[b.name] = work / preset / f"{b.name}.json"
            write_controller(ControllerParams(**dict(b.params)), files[b.name], LAYOUT)
        selection = scripted_selection(
            "trifinger-push", behaviours,
            _measured({b.name: 100.0 + 50 * i for i, b in enumerate(reversed(behaviours))}),
            {n: str(p.with_suffix("")) for n, p in files.items()},
            {n: file_sha256(p) for n, p in files.items()}, PROTOCOL)
        export_to_zoo(selection, "trifinger-push", preset, "scripted", tmp_path / "zoo")
    pair = selection_from_zoo(tmp_path / "zoo", "trifinger-push", "pair")
    assert [p["controller"] for p in pair["policies"]] == [
        b.name for b in recipes["pair"].collected]
    standard = selection_from_zoo(tmp_path / "zoo", "trifinger-push", "standard")
    assert len(standard["policies"]) == 6
    fresh = selection_from_zoo(tmp_path / "zoo", "trifinger-push", "fresh")
    assert fresh["source"].endswith("(pair preset)")  # the layout on the board
    assert [p["controller"] for p in fresh["policies"]] == [
        p["controller"] for p in pair["policies"]]
    assert not list((tmp_path / "zoo" / "trifinger-push").glob("*.pt"))
    expert = recipes["pair"].collected[0].name  # in both layouts, one file
    shared = tmp_path / "zoo" / "trifinger-push" / f"trifinger-push-scripted-{expert}.json"
    shared.write_text(shared.read_text().replace('"kp": 150.0', '"kp": 151.0'))
    with pytest.raises(MbbenchError, match="sha256 mismatch"):
        selection_from_zoo(tmp_path / "zoo", "trifinger-push", "pair")


def test_a_trifinger_task_without_the_extra_says_how_to_install_it(monkeypatch):
    from mbbench.generate.envs import make_env

    for module in ("trifinger_rl_datasets", "trifinger_rl_datasets.sim_env"):
        monkeypatch.setitem(sys.modules, module, None)  # as if not installed
    with pytest.raises(MbbenchError, match=r"trifinger-push.*pip install 'mbbench\[trifinger\]'"):
        make_env(get_task("trifinger-push")).reset(seed=0)


@pytest.mark.parametrize(("task", "preset", "select_episodes", "apart_on_select"), [
    ("trifinger-push", "standard", 24, True), ("trifinger-push", "pair", 24, True),
    ("trifinger-lift", "standard", 12, True), ("trifinger-lift", "pair", 12, False)])
def test_the_committed_zoo_holds_each_trifinger_layout(task, preset, select_episodes,
                                                       apart_on_select):
    """`--from-zoo` on the published controllers: every file matches its sha256, the labels
    follow the recipes, each selection records how its tiers were measured, and the tiers
    hold in every current dataset's collected data (Lift's pair is not apart on its 12
    select episodes, only in the 31 collected each: zoo/README.md)."""
    import json
    from pathlib import Path

    zoo = Path(__file__).resolve().parents[1] / "zoo"
    recipe = get_task(task).recipes[preset]
    selection = selection_from_zoo(zoo, task, preset)
    assert [p["controller"] for p in selection["policies"]] == [b.name for b in recipe.collected]
    assert [p["tier"] for p in selection["policies"]] == [b.tier for b in recipe.collected]
    assert selection["reevaluated"]["episodes"] == select_episodes
    assert selection["tiers_apart"] == apart_on_select
    published = json.loads((zoo / "datasets.json").read_text())["datasets"]
    current = [v for k, v in published.items()
               if k.startswith(f"mbbench/{task}/{preset}-") and "superseded_by" not in v]
    assert len(current) == 3 and all(v["collected_tiers"]["apart"] for v in current)


def test_the_select_stage_measures_each_behaviour_once_and_resumes_from_its_cache(
        tmp_path, monkeypatch):
    from mbbench.generate import confirm
    from mbbench.generate.scripted import controller_path, select_scripted

    behaviours = get_task("trifinger-push").recipe("standard").behaviours
    for b in behaviours:
        write_controller(ControllerParams(**dict(b.params)), controller_path(tmp_path, b),
                         LAYOUT)
    returns = {b.name: 100.0 + 60 * (len(behaviours) - i) for i, b in enumerate(behaviours)}
    returns["idle"] = 50.0
    calls = []

    def fake(job):
        calls.append(job.weights)
        name = job.weights.rsplit("/", 1)[-1]
        return {"sha256": job.sha256, "return_mean": returns[name], "return_std": 1.0,
                **confirm.measurement_protocol(get_task(job.task).recipe(job.preset))}

    monkeypatch.setattr(confirm, "evaluate_checkpoint", fake)
    first = select_scripted("trifinger-push", "standard", tmp_path)
    assert len(calls) == len(behaviours)  # the floor is measured too
    assert first["scale"]["floor"] == 50.0 and first["floor_behaviour"]["controller"] == "idle"
    again = select_scripted("trifinger-push", "standard", tmp_path)
    assert len(calls) == len(behaviours) and again == first  # all from the cache
    controller_path(tmp_path, behaviours[1]).unlink()
    with pytest.raises(MbbenchError, match="controller files missing"):
        select_scripted("trifinger-push", "standard", tmp_path)
