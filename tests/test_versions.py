"""Dataset versions: the id's -vN goes up whenever a dataset's bytes change."""

import numpy as np
import pytest

from mbbench import storage
from mbbench.cli import main
from mbbench.d4rl_io import write_npz
from mbbench.errors import MbbenchError
from mbbench.generate import manifest
from mbbench.generate.mix import mix_task
from mbbench.generate.pipeline import Generation, record_rebuilds, unpublished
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


def test_a_rebuild_is_published_beside_the_version_it_rebuilds(tmp_path, datasets_root,
                                                              capsys):
    zoo_manifest = tmp_path / "datasets.json"
    pen = "mbbench/pen/standard-mixed"
    manifest.update_manifest({f"{pen}-v0": entry("old")}, zoo_manifest)
    manifest.update_manifest({f"{pen}-v1": entry("aaa")}, zoo_manifest)
    here = {"cpu": "AMD EPYC", "torch_cpu_capability": "AVX2"}
    manifest.update_manifest({f"{pen}-v2": {**entry("zzz"), "built_on": here}})  # local build
    assert record_rebuilds({f"{pen}-v2": "zzz"}, zoo_manifest) == {f"{pen}-v2": f"{pen}-v1"}
    entries = manifest.read_manifest(zoo_manifest)
    rebuild = entries[f"{pen}-v2"]
    assert rebuild["rebuild_of"] == f"{pen}-v1" and rebuild["built_on"] == here
    assert "mujoco" in rebuild["stack"] and "superseded_by" not in entries[f"{pen}-v1"]
    assert list(manifest.current_entries(entries)) == [f"{pen}-v1"]  # the board's version
    assert {r["id"]: r["status"] for r in manifest.verify(zoo_manifest)} == {
        f"{pen}-v0": "superseded", f"{pen}-v1": "missing", f"{pen}-v2": "rebuild"}
    assert [r["status"] for r in manifest.verify(zoo_manifest, [f"{pen}-v2"])] == ["missing"]
    assert unpublished({f"{pen}-v2": "zzz"}, zoo_manifest) == []  # a known build: no warning
    main(["verify", "--manifest", str(zoo_manifest)])
    printed = capsys.readouterr().out
    assert f"rebuild         manifest zzz  not checked: of {pen}-v1" in printed
    assert ("0 ok, 0 equivalent (other bytes), 0 bad, 1 missing, 2 not checked (superseded or "
            "rebuilds)") in printed
    assert record_rebuilds({f"{pen}-v2": "zzz"}, zoo_manifest) == {}  # recorded once
    manifest.update_manifest({f"{pen}-v3": entry("new")}, zoo_manifest)
    entries = manifest.read_manifest(zoo_manifest)
    assert {i: e.get("superseded_by") for i, e in entries.items()} == {
        f"{pen}-v0": f"{pen}-v3", f"{pen}-v1": f"{pen}-v3", f"{pen}-v2": f"{pen}-v3",
        f"{pen}-v3": None}  # a new version supersedes the rebuild with its original


def test_a_dataset_never_published_is_recorded_as_its_first_version(tmp_path, datasets_root):
    """The fresh suite's datasets have no version in the zoo until a machine records its own."""
    zoo_manifest = tmp_path / "datasets.json"
    manifest.update_manifest({"mbbench/pen/standard-mixed-v0": entry("aaa")}, zoo_manifest)
    here = {"cpu": "AMD EPYC", "torch_cpu_capability": "AVX2"}
    fresh = "mbbench/pen/fresh-mixed-v0"
    manifest.update_manifest({fresh: {**entry("fff"), "built_on": here}})  # local build
    assert record_rebuilds({fresh: "fff"}, zoo_manifest) == {fresh: None}
    recorded = manifest.read_manifest(zoo_manifest)[fresh]
    assert recorded["sha256"] == "fff" and recorded["built_on"] == here
    assert "rebuild_of" not in recorded and "mujoco" in recorded["stack"]
    assert fresh in manifest.current_entries(manifest.read_manifest(zoo_manifest))
    assert unpublished({fresh: "fff"}, zoo_manifest) == []
    (line,) = unpublished({"mbbench/pen/fresh-noisy-v0": "ggg"}, zoo_manifest)
    assert "no version of it is published" in line and "first version" in line


def test_a_rebuild_names_a_version_of_its_own_dataset(tmp_path, datasets_root):
    zoo_manifest = tmp_path / "datasets.json"
    manifest.update_manifest({"mbbench/pen/standard-mixed-v0": entry("aaa")}, zoo_manifest)
    with pytest.raises(MbbenchError, match="is not a version of the same dataset"):
        manifest.update_manifest({"mbbench/door/standard-mixed-v1": {
            **entry("yyy"), "rebuild_of": "mbbench/pen/standard-mixed-v0"}}, zoo_manifest)
    with pytest.raises(MbbenchError, match="needs --from-zoo"):
        Generation(tasks=["pen"], preset="standard", record_rebuild=True)
    with pytest.raises(MbbenchError, match="cannot go with --export-zoo"):
        Generation(tasks=["pen"], preset="standard", record_rebuild=True,
                   from_zoo=tmp_path, export_zoo=tmp_path)


def test_an_adopted_rebuild_supersedes_the_version_it_rebuilt(tmp_path, capsys):
    """The board's version becomes the rebuild (its fingerprint and bytes come with it); the
    version it rebuilt stays in the manifest as the build it came from, not checked by a plain
    verify, and a second adoption or a non-rebuild is refused by name."""
    path = tmp_path / "datasets.json"
    pen = "mbbench/pen/standard-mixed"
    manifest.update_manifest({f"{pen}-v1": entry("aaa")}, path)
    manifest.update_manifest({f"{pen}-v2": {**entry("bbb"), "rebuild_of": f"{pen}-v1",
                                            "fingerprint": {"format": 1}}}, path)
    assert list(manifest.current_entries(manifest.read_manifest(path))) == [f"{pen}-v1"]
    assert main(["adopt-rebuild", f"{pen}-v2", "--manifest", str(path)]) == 0
    assert "supersedes mbbench/pen/standard-mixed-v1" in capsys.readouterr().out
    entries = manifest.read_manifest(path)
    assert list(manifest.current_entries(entries)) == [f"{pen}-v2"]
    adopted = entries[f"{pen}-v2"]
    assert adopted["rebuilt_from"] == f"{pen}-v1" and "rebuild_of" not in adopted
    assert adopted["fingerprint"] == {"format": 1}
    assert entries[f"{pen}-v1"]["superseded_by"] == f"{pen}-v2"
    assert manifest.other_build_shas(entries) == {"aaa"}
    with pytest.raises(MbbenchError, match=f"{pen}-v2: not a published rebuild"):
        manifest.adopt_rebuilds([f"{pen}-v2"], path)
    manifest.update_manifest({f"{pen}-v3": {**entry("ccc"), "rebuild_of": f"{pen}-v1"}}, path)
    with pytest.raises(MbbenchError, match="is no longer the current one"):
        manifest.adopt_rebuilds([f"{pen}-v3"], path)
