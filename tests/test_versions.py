"""Dataset versions: the id's -vN goes up whenever a dataset's bytes change."""

import numpy as np
import pytest

from mbbench import storage
from mbbench.d4rl_io import write_npz
from mbbench.errors import MbbenchError
from mbbench.generate import manifest
from mbbench.generate.mix import mix_task
from mbbench.generate.pipeline import unpublished
from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.provenance import machine
from mbbench.tasks import VARIANTS


def entry(sha):
    return {"sha256": sha, "episodes": 1, "transitions": 1}


def test_version_for_reuses_a_known_hash_and_bumps_a_new_one():
    known = [{"mbbench/hopper/standard-mixed-v0": entry("aaa"),
              "mbbench/hopper/standard-mixed-v1": entry("bbb"),
              "mbbench/ant/standard-mixed-v4": entry("ccc")}]
    assert manifest.version_for("mbbench/hopper/standard-mixed", "aaa", known) == 0
    assert manifest.version_for("mbbench/hopper/standard-mixed", "bbb", known) == 1
    assert manifest.version_for("mbbench/hopper/standard-mixed", "new", known) == 2
    assert manifest.version_for("mbbench/walker2d/standard-mixed", "new", known) == 0
    with pytest.raises(MbbenchError, match="no -vN version suffix"):
        manifest.split_version("mbbench/hopper/standard-mixed")


def test_older_versions_are_marked_superseded_and_not_verified(tmp_path):
    path = tmp_path / "datasets.json"
    manifest.update_manifest({"mbbench/hopper/standard-mixed-v0": entry("aaa")}, path)
    manifest.update_manifest({"mbbench/hopper/standard-mixed-v1": entry("bbb")}, path)
    entries = manifest.read_manifest(path)
    assert entries["mbbench/hopper/standard-mixed-v0"]["superseded_by"] == \
        "mbbench/hopper/standard-mixed-v1"
    assert list(manifest.current_entries(entries)) == ["mbbench/hopper/standard-mixed-v1"]
    rows = {r["id"]: r["status"] for r in manifest.verify(path)}
    assert rows == {"mbbench/hopper/standard-mixed-v0": "superseded",
                    "mbbench/hopper/standard-mixed-v1": "missing"}


def _collected(tmp_path, seed):
    """Six behaviours' rollouts as the collect stage leaves them (one .npz per label)."""
    data = make_toy_dataset(ToyConfig(episodes_per_behaviour=6, seed=seed))
    paths, records = [], []
    for label in range(6):
        part = data.select_episodes(data.labels == label)
        paths.append(write_npz(part, tmp_path / f"seed{seed}-behaviour-{label}.npz"))
        records.append({"label": label, "n_episodes": part.n_episodes,
                        "sha256": part.sha256()})
    tiers = ["expert"] * 2 + ["intermediate"] * 2 + ["weak"] * 2
    selection = {"policies": [{"label": k, "tier": t, "policy_id": f"p{k}"}
                              for k, t in enumerate(tiers)],
                 "scale": {"floor": 0.0, "best": 1.0}, "tiers_met": False,
                 "tiers_separated": False}
    return selection, records, paths


def test_a_changed_dataset_gets_the_next_version(tmp_path, datasets_root, monkeypatch):
    import dataclasses

    from mbbench import tasks

    toy = dataclasses.replace(tasks.TASKS["toy"], recipes=tasks.TASKS["hopper"].recipes)
    monkeypatch.setitem(tasks.TASKS, "toy", toy)  # the toy has no generation recipe of its own
    committed = tmp_path / "zoo-datasets.json"
    first = mix_task("toy", "smoke", *_collected(tmp_path, 0), tmp_path / "mix0.json",
                     [committed])
    assert sorted(first) == [f"mbbench/toy/smoke-{v}-v0" for v in sorted(VARIANTS)]
    manifest.update_manifest(manifest.read_manifest(), committed)  # "publish" v0
    again = mix_task("toy", "smoke", *_collected(tmp_path, 0), tmp_path / "mix0b.json",
                     [committed])
    assert again == first  # same bytes, same version
    changed = mix_task("toy", "smoke", *_collected(tmp_path, 1), tmp_path / "mix1.json",
                       [committed])
    assert sorted(changed) == [f"mbbench/toy/smoke-{v}-v1" for v in sorted(VARIANTS)]
    assert storage.exists("mbbench/toy/smoke-mixed-v0") and storage.exists(
        "mbbench/toy/smoke-mixed-v1")
    local = manifest.read_manifest()
    assert local["mbbench/toy/smoke-mixed-v0"]["superseded_by"] == "mbbench/toy/smoke-mixed-v1"
    assert local["mbbench/toy/smoke-mixed-v1"]["collected_tiers"]["gaps"]
    assert local["mbbench/toy/smoke-mixed-v1"]["built_on"] == machine()
    assert not np.isnan(local["mbbench/toy/smoke-mixed-v1"]["collected_tiers"]["gaps"]).any()


def test_a_zoo_rebuild_that_matches_no_published_bytes_is_named_with_the_stack(tmp_path):
    zoo_manifest = tmp_path / "datasets.json"
    manifest.update_manifest({"mbbench/pen/standard-mixed-v1": entry("aaa"),
                              "mbbench/pen/standard-noisy-v1": {
                                  **entry("bbb"), "built_on": {"torch_cpu_capability": "AVX512"}}},
                             zoo_manifest)
    warnings = unpublished({"mbbench/pen/standard-mixed-v1": "aaa",
                            "mbbench/pen/standard-noisy-v2": "zzz"}, zoo_manifest)
    assert len(warnings) == 1
    assert "mbbench/pen/standard-noisy-v2 matches no dataset published" in warnings[0]
    assert "mujoco " in warnings[0] and "pyproject.toml" in warnings[0]
    assert f"torch CPU kernels here: {machine()['torch_cpu_capability']}" in warnings[0]
    assert "the published one's: AVX512" in warnings[0]
    unrecorded = unpublished({"mbbench/pen/standard-mixed-v2": "zzz"}, zoo_manifest)
    assert "the published one's: unrecorded" in unrecorded[0]
