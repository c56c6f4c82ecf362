"""Fingerprints: two builds of one recipe are equivalent, other policies or noise are not."""

from __future__ import annotations

import numpy as np
import pytest

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.generate import fingerprint as fp
from mbbench.generate import manifest

#: per label: (action bias, action noise)
BEHAVIOURS = {0: (0.6, 0.2), 1: (0.2, 0.2), 2: (-0.2, 0.3), 3: (-0.6, 0.3)}


def build(seed: int, behaviours=BEHAVIOURS, episodes: int = 60) -> Trajectories:
    """One collection of a fixed recipe: ``seed`` decides only the rollouts."""
    rng = np.random.default_rng(seed)
    parts = {k: [] for k in ("obs", "act", "rew", "len", "label")}
    for label, (bias, noise) in behaviours.items():
        for _ in range(episodes):
            length = int(rng.integers(30, 61))
            obs = rng.standard_normal((length, 3))
            act = np.clip(bias + 0.5 * obs[:, :2] + noise * rng.standard_normal((length, 2)),
                          -1, 1)
            parts["obs"].append(obs)
            parts["act"].append(act)
            parts["rew"].append(-np.abs(act).sum(axis=1))
            parts["len"].append(length)
            parts["label"].append(label)
    n = sum(parts["len"])
    starts = np.concatenate([[0], np.cumsum(parts["len"])])
    truncations = np.zeros(n, dtype=bool)
    truncations[starts[1:] - 1] = True
    obs = np.concatenate(parts["obs"])
    following = np.roll(obs, -1, axis=0)  # Minari keeps one observation sequence per episode
    return Trajectories.from_arrays(obs, np.concatenate(parts["act"]), np.concatenate(parts["rew"]),
                                    following, np.zeros(n, dtype=bool), truncations, starts,
                                    labels=np.array(parts["label"]),
                                    metadata={"collected_tiers": {"ordered": True,
                                                                  "apart": True}})


@pytest.fixture(scope="module")
def published():
    data = build(seed=1)
    return data, fp.fingerprint(data), fp.measure_tolerance(data, splits=30)["max_z"]


def test_a_same_recipe_rebuild_with_other_bytes_is_equivalent(published):
    data, fingerprint, tolerance = published
    rebuild = build(seed=2)
    assert rebuild.sha256() != data.sha256()
    assert 2.0 < tolerance < 8.0  # a max over about 200 statistics of two random halves
    assert fp.compare(fingerprint, fp.fingerprint(rebuild), tolerance) == []
    assert fp.fingerprint(data) == fingerprint  # a function of the bytes alone


@pytest.mark.parametrize(("change", "label", "statistic"), [
    ({2: (0.0, 0.3)}, "2", "action_mean"),  # another policy
    ({3: (-0.6, 0.45)}, "3", "action_std"),  # another noise level
])
def test_another_policy_or_noise_level_is_not_equivalent_and_is_named(published, change, label,
                                                                      statistic):
    _, fingerprint, tolerance = published
    findings = fp.compare(fingerprint, fp.fingerprint(build(3, {**BEHAVIOURS, **change})),
                          tolerance)
    assert findings and {f.label for f in findings} == {label}
    assert any(f.statistic.startswith(statistic) for f in findings), [str(f) for f in findings]
    assert f"label {label}: {statistic}" in "; ".join(map(str, findings))


def test_a_dropped_behaviour_or_other_episode_counts_are_named(published):
    _, fingerprint, tolerance = published
    dropped = {k: v for k, v in BEHAVIOURS.items() if k != 1}
    findings = fp.compare(fingerprint, fp.fingerprint(build(4, dropped)), tolerance)
    assert [str(f) for f in findings] == ["label 1: behaviour present -> absent"]
    fewer = fp.compare(fingerprint, fp.fingerprint(build(4, episodes=50)), tolerance)
    assert {f.statistic for f in fewer} == {"episodes"} and len(fewer) == 4


def test_a_label_too_small_to_bootstrap_is_judged_by_its_count_alone():
    """Three episodes that share a value give a bootstrap standard error of 0, so any other
    value would be infinitely many errors away: such a label's statistics are not judged, and
    measuring a tolerance skips halves that small."""
    small = {0: (0.6, 0.2), 1: (0.2, 0.2)}
    a = fp.fingerprint(build(5, small, episodes=fp.MIN_JUDGED - 1))
    b = fp.fingerprint(build(6, {0: (0.6, 0.2), 1: (-0.6, 0.2)}, episodes=fp.MIN_JUDGED - 1))
    assert fp.compare(a, b, tolerance=3.0) == []
    tiny = build(7, small, episodes=2 * fp.MIN_JUDGED - 1)  # halves of 9 episodes
    assert fp.z_scores(*[fp.fingerprint(tiny)] * 2)  # the whole labels are judged
    with pytest.raises(MbbenchError, match="no label"):
        fp.measure_tolerance(tiny, splits=2)

@pytest.mark.slow
def test_verify_judges_other_bytes_by_the_fingerprint_and_says_when_there_is_none(
        published, tmp_path, monkeypatch):
    from mbbench import storage

    data, fingerprint, tolerance = published
    monkeypatch.setattr(fp, "tolerance_for", lambda task: tolerance)
    storage.save_dataset(build(seed=2), "user/synthetic/mixed-v0")
    storage.save_dataset(build(seed=5, episodes=50), "user/synthetic/short-v0")
    path = tmp_path / "datasets.json"
    entry = {"sha256": data.sha256(), "task": "synthetic", "episodes": data.n_episodes}
    manifest.update_manifest({"user/synthetic/mixed-v0": {**entry, "fingerprint": fingerprint},
                              "user/synthetic/short-v0": {**entry, "fingerprint": fingerprint}},
                             path)
    rows = {r["id"]: r for r in manifest.verify(path)}
    assert rows["user/synthetic/mixed-v0"]["status"] == "equivalent"
    assert rows["user/synthetic/short-v0"]["status"] == "not-equivalent"
    assert "label 0: episodes 60 -> 50" in rows["user/synthetic/short-v0"]["detail"]
    old = tmp_path / "old.json"  # a manifest from before fingerprints
    manifest.update_manifest({"user/synthetic/mixed-v0": entry}, old)
    (row,) = manifest.verify(old)
    assert row["status"] == "mismatch" and "no fingerprint recorded" in row["detail"]
    with pytest.raises(MbbenchError, match="is missing or of another format"):
        fp.compare({"labels": {}}, fingerprint, tolerance)


@pytest.mark.slow
def test_a_fingerprint_is_recorded_only_from_the_published_bytes(tmp_path):
    from mbbench import storage

    storage.save_dataset(build(seed=1), "user/synthetic/mixed-v0")
    path = tmp_path / "datasets.json"
    manifest.update_manifest({"user/synthetic/mixed-v0": {"sha256": "0" * 64}}, path)
    with pytest.raises(MbbenchError, match="are not the published ones"):
        manifest.record_fingerprint("user/synthetic/mixed-v0", path)
    local = storage.load_dataset("user/synthetic/mixed-v0")
    manifest.update_manifest({"user/synthetic/mixed-v0": {"sha256": local.sha256()}}, path)
    recorded = manifest.record_fingerprint("user/synthetic/mixed-v0", path)
    assert manifest.read_manifest(path)["user/synthetic/mixed-v0"]["fingerprint"] == recorded


def test_a_task_without_a_measured_tolerance_is_a_clear_error(tmp_path):
    with pytest.raises(MbbenchError, match="no measured fingerprint tolerance for task 'moon'"):
        fp.tolerance_for("moon", tmp_path / "none.json")
    fp.record_tolerance("moon", ["a", "b"], [{"max_z": 4.2}, {"max_z": 3.1}], tmp_path / "t.json")
    assert fp.tolerance_for("moon", tmp_path / "t.json") == 4.2


def test_measuring_a_new_version_keeps_the_earlier_versions_measurements(tmp_path):
    """A task's tolerance covers every dataset measured on it: a new version's measurement
    adds to the old ones (the tolerance only grows), and a dataset measured again replaces its
    own entry."""
    path = tmp_path / "t.json"
    fp.record_tolerance("moon", ["moon/mixed-v0", "moon/noisy-v0"],
                        [{"max_z": 5.7}, {"max_z": 3.0}], path)
    fp.record_tolerance("moon", ["moon/mixed-v1"], [{"max_z": 4.1}], path)
    assert fp.tolerance_for("moon", path) == 5.7
    fp.record_tolerance("moon", ["moon/mixed-v0"], [{"max_z": 2.0}], path)
    entry = fp.read_tolerances(path)["moon"]
    assert entry["datasets"] == ["moon/noisy-v0", "moon/mixed-v1", "moon/mixed-v0"]
    assert [m["max_z"] for m in entry["measured"]] == [3.0, 4.1, 2.0]
    assert entry["tolerance"] == 4.1


def test_an_equivalent_build_answers_to_the_published_id_and_the_board_counts_its_rows(
        published, tmp_path, monkeypatch):
    """Other bytes, equivalent by the fingerprints: stored under the published id, listed by
    --record-rebuild as an equivalent build, and rows on it are current on the board; a build
    that is not equivalent gets a version of its own."""
    from mbbench.board.page import split_stale
    from mbbench.evaluation.rows import ResultRow
    from mbbench.generate import pipeline
    from mbbench.generate.mix import store_versioned

    data, fingerprint, tolerance = published
    monkeypatch.setattr(fp, "read_tolerances",
                        lambda path=None: {"synthetic": {"tolerance": tolerance}})
    zoo = tmp_path / "zoo.json"
    where = {"task": "synthetic", "preset": "standard", "variant": "mixed"}
    manifest.update_manifest({"user/synthetic/standard-mixed-v3": {
        "sha256": data.sha256(), **where, "fingerprint": fingerprint}}, zoo)
    known = [manifest.read_manifest(), manifest.read_manifest(zoo)]
    target, sha = store_versioned(build(seed=2), "user/synthetic/standard-mixed", known, "",
                                  {**where, "built_on": {"torch_cpu_capability": "AVX2"}})
    assert target == "user/synthetic/standard-mixed-v3" and sha != data.sha256()
    assert manifest.read_manifest()[target]["equivalent_to"] == data.sha256()
    assert "equivalent to them" in pipeline.unpublished({target: sha}, zoo)[0]
    assert pipeline.record_rebuilds({target: sha}, zoo) == {target: target}
    entry = manifest.read_manifest(zoo)[target]
    assert [b["sha256"] for b in entry["equivalent_builds"]] == [sha]
    rows = [ResultRow(method="m", dataset=target, seed=0, dataset_sha256=s, **where)
            for s in (data.sha256(), sha, "f" * 64)]
    current, stale = split_stale(rows, manifest.read_manifest(zoo))
    assert [r.dataset_sha256 for r in current] == [data.sha256(), sha]
    assert [r.dataset_sha256 for r in stale] == ["f" * 64]
    other, _ = store_versioned(build(seed=3, behaviours={**BEHAVIOURS, 2: (0.0, 0.3)}),
                               "user/synthetic/standard-mixed", known, "", where)
    assert other == "user/synthetic/standard-mixed-v4"
