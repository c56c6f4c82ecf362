"""End-to-end generation on the smoke preset: Hopper, one Adroit task, determinism, resume."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mbbench import storage
from mbbench.generate import confirm, manifest
from mbbench.generate.pipeline import Generation, generate
from mbbench.generate.policy_io import file_sha256
from mbbench.generate.train import TrainJob, read_progress, train_seed
from mbbench.generate.variants import IMBALANCED_SHARES
from mbbench.tasks import CONFIRM_SEED, VARIANTS, dataset_id

pytestmark = pytest.mark.slow
#: the tests on the Hopper smoke zoo share one worker under pytest-xdist, so its session
#: fixture trains it once; the others spread over the workers
on_the_hopper_zoo = pytest.mark.xdist_group("hopper-smoke")


def generate_cmd(task: str, workdir: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "mbbench.cli", "generate", task, "--preset", "smoke",
            "--workdir", str(workdir), "--quiet", *extra]


def run_cli(args: list[str], root: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MINARI_DATASETS_PATH": str(root)}
    return subprocess.run(args, env=env, capture_output=True, text=True, timeout=600)


def generated_shas(root: Path, task: str) -> dict[str, str]:
    return {v: manifest.read_manifest(root / "datasets.json")[dataset_id(task, "smoke", v)]
            ["sha256"] for v in VARIANTS}


@pytest.fixture(scope="session")
def hopper_smoke(tmp_path_factory):
    """`mbbench generate hopper --preset smoke`, run once for the whole session."""
    base = tmp_path_factory.mktemp("hopper-smoke")
    out = run_cli(generate_cmd("hopper", base / "work"), base / "minari")
    assert out.returncode == 0, out.stderr[-2000:]
    return base, out.stdout


def load(root: Path, task: str, variant: str, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return storage.load_dataset(dataset_id(task, "smoke", variant), verify=True)


@on_the_hopper_zoo
def test_hopper_smoke_builds_three_labelled_variants(hopper_smoke, monkeypatch):
    base, stdout = hopper_smoke
    assert "selected behaviour policies" in stdout and stdout.count("sha256") == 3
    mixed, imbalanced, noisy = (load(base / "minari", "hopper", v, monkeypatch)
                                for v in VARIANTS)
    assert mixed.n_behaviours == 6 and sorted(set(mixed.labels)) == list(range(6))
    policies = mixed.metadata["policies"]
    assert [p["tier"] for p in policies] == ["expert"] * 2 + ["intermediate"] * 2 + ["weak"] * 2
    assert len({p["seed"] for p in policies}) == 6
    # each behaviour has at least its budget of whole episodes
    per_label = np.bincount(mixed.step_labels(), minlength=6)
    assert (per_label >= 2_000).all()
    assert len(mixed.metadata["episode_seeds"]) == mixed.n_episodes
    # the check of the tiers in the data is stored with it and reported by generate
    held = mixed.metadata["collected_tiers"]
    returns = mixed.summary()["mean_return_per_label"]
    assert {int(k): v for k, v in held["mean_return_per_label"].items()} == pytest.approx(returns)
    assert "in the collected data" in stdout
    # imbalanced: shares 5:5:3:3:1:1 within one trajectory
    counts = np.bincount(imbalanced.labels, minlength=6)
    scale = counts[0] / IMBALANCED_SHARES[0]
    assert np.all(np.abs(counts - scale * np.array(IMBALANCED_SHARES)) <= 1), counts
    # noisy differs from mixed only in observations and actions
    for name in ("rewards", "terminations", "truncations", "episode_starts", "labels"):
        np.testing.assert_array_equal(getattr(noisy, name), getattr(mixed, name))
    for name in ("observations", "actions"):
        diff = getattr(noisy, name) - getattr(mixed, name)
        span = getattr(mixed, name).max(0) - getattr(mixed, name).min(0)
        assert (diff != 0).mean() > 0.99
        assert np.all(diff.std(0) <= 0.2 * span + 1e-6)  # std at most 20% of the span


@on_the_hopper_zoo
def test_hopper_smoke_is_in_the_manifest_and_verifies(hopper_smoke, monkeypatch):
    base, _ = hopper_smoke
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(base / "minari"))
    rows = manifest.verify()
    assert {r["id"] for r in rows} == {dataset_id("hopper", "smoke", v) for v in VARIANTS}
    assert all(r["status"] == "ok" for r in rows)


@on_the_hopper_zoo
def test_rerun_is_idempotent_and_a_killed_run_resumes_to_the_same_bytes(hopper_smoke, tmp_path):
    """A second generation, killed during collection and rerun, matches the first one (it
    starts from the first one's trained seeds: resuming a training is the test below)."""
    base, _ = hopper_smoke
    expected = generated_shas(base / "minari", "hopper")
    root, work = tmp_path / "minari", tmp_path / "work"
    shutil.copytree(base / "work" / "smoke" / "hopper" / "train",
                    work / "smoke" / "hopper" / "train")
    env = {**os.environ, "MINARI_DATASETS_PATH": str(root)}
    proc = subprocess.Popen(generate_cmd("hopper", work), env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    marker = work / "smoke" / "hopper" / "collect" / "behaviour-0.json"
    deadline = time.monotonic() + 300
    while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert marker.exists(), "the run never reached the collect stage"
    out = run_cli(generate_cmd("hopper", work), root)
    assert out.returncode == 0, out.stderr[-2000:]
    assert generated_shas(root, "hopper") == expected
    # a third run finds everything done and changes nothing
    mtime = (root / "datasets.json").stat().st_mtime_ns
    again = run_cli(generate_cmd("hopper", work), root)
    assert again.returncode == 0 and (root / "datasets.json").stat().st_mtime_ns == mtime


@on_the_hopper_zoo
def test_zoo_round_trip_and_tampered_policies(hopper_smoke, tmp_path):
    base, _ = hopper_smoke
    zoo = tmp_path / "zoo"
    out = run_cli(generate_cmd("hopper", base / "work", "--export-zoo", str(zoo)),
                  base / "minari")  # every stage is done: selects again, exports, skips the rest
    assert out.returncode == 0, out.stderr[-2000:]
    assert manifest.read_manifest(zoo / "datasets.json") == manifest.read_manifest(
        base / "minari" / "datasets.json")
    doc = json.loads((zoo / "manifest.json").read_text())
    assert [p["label"] for p in doc["policies"]] == list(range(6))
    assert all(p["sha256"] == file_sha256(zoo / (p["path"] + ".pt")) for p in doc["policies"])
    # collecting from the zoo reproduces the datasets without training
    root = tmp_path / "minari"
    out = run_cli(generate_cmd("hopper", tmp_path / "work", "--from-zoo", str(zoo)), root)
    assert out.returncode == 0, out.stderr[-2000:]
    assert generated_shas(root, "hopper") == generated_shas(base / "minari", "hopper")
    assert "matches no dataset published" not in out.stdout
    # a tampered policy is refused with a one-line error and the datasets stay as they were
    weights = zoo / (doc["policies"][3]["path"] + ".pt")
    weights.write_bytes(weights.read_bytes() + b"\0")
    before = generated_shas(root, "hopper")
    out = run_cli(generate_cmd("hopper", tmp_path / "work2", "--from-zoo", str(zoo)), root)
    assert out.returncode == 2
    assert "sha256 mismatch" in out.stderr and "Traceback" not in out.stderr
    weights.unlink()
    out = run_cli(generate_cmd("hopper", tmp_path / "work2", "--from-zoo", str(zoo)), root)
    assert out.returncode == 2 and "policy file missing" in out.stderr
    assert generated_shas(root, "hopper") == before


def test_killed_training_resumes_from_its_last_checkpoint(tmp_path):
    directory = tmp_path / "seed-0"
    code = ("from mbbench.generate.train import TrainJob, train_seed; "
            f"train_seed(TrainJob('hopper', 'smoke', 0, {str(directory)!r}))")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline:
        record = read_progress(directory) if (directory / "progress.json").exists() else None
        if record and len(record["checkpoints"]) >= 2:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = read_progress(directory)
    assert before is not None and not before["done"], "training finished before the kill"
    kept = {c["step"]: c["sha256"] for c in before["checkpoints"]}
    after = train_seed(TrainJob("hopper", "smoke", 0, str(directory)))
    assert after["done"] and after["resumed_at"] and after["resumed_at"][0] >= max(kept)
    steps = [c["step"] for c in after["checkpoints"]]
    assert steps == sorted(set(steps)) and steps[0] == 0 and steps[-1] >= 4_096
    for c in after["checkpoints"]:
        if c["step"] in kept:
            assert c["sha256"] == kept[c["step"]]
        assert file_sha256(directory / (c["weights"] + ".pt")) == c["sha256"]


def test_door_smoke_end_to_end(tmp_path, monkeypatch, override_recipe):
    """One Adroit task through every stage (200-step episodes, 28-d actions), in process on a
    smaller smoke budget (one PPO update per seed, five episodes per behaviour): the Hopper
    tests above run the same stages through the CLI."""
    override_recipe("door", "smoke", train_steps=1_024, transitions_per_policy=1_000)
    root = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    generate(Generation(["door"], "smoke", workdir=tmp_path / "work", progress=False),
             report=lambda _: None)
    data = load(root, "door", "mixed", monkeypatch)
    assert data.n_behaviours == 6 and data.act_dim == 28 and data.obs_dim == 39
    assert (data.episode_lengths == 200).all() and data.n_episodes == 6 * 5
    assert "gymnasium-robotics" in data.metadata["versions"]
    assert data.metadata["env_id"] == "mbbench/AdroitHandDoor-v2"  # the corrected reward
    assert "corrected hand-to-object reward" in data.metadata["env_notes"]


def test_generate_without_trained_seeds_for_select_is_a_clean_error(tmp_path):
    out = run_cli(generate_cmd("hopper", tmp_path / "work", "--stage", "select"),
                  tmp_path / "minari")
    assert out.returncode == 2 and "has not finished training" in out.stderr
    assert "Traceback" not in out.stderr


@on_the_hopper_zoo
def test_the_select_stage_reevaluates_real_checkpoints(hopper_smoke, tmp_path, override_recipe):
    """On the smoke Hopper runs: the selection's returns come from fresh evaluation seeds."""
    base, _ = hopper_smoke
    work = tmp_path / "work"
    shutil.copytree(base / "work" / "smoke" / "hopper" / "train",
                    work / "smoke" / "hopper" / "train")
    override_recipe("hopper", "smoke", select_episodes=3)
    generate(Generation(["hopper"], "smoke", stage="select", workdir=work, progress=False),
             report=lambda _: None)
    selection = json.loads((work / "smoke" / "hopper" / "select.json").read_text())
    record = selection["reevaluated"]
    assert record["episodes"] == 3 and record["first_seed"] == CONFIRM_SEED
    measured = {(c["seed"], c["step"]): c["return_mean"] for c in record["checkpoints"]}
    for p in selection["policies"]:
        assert p["return_mean"] == measured[p["seed"], p["step"]]
    expected = confirm.evaluate_checkpoint(confirm.ConfirmJob(
        "hopper", "smoke", selection["policies"][0]["weights"], selection["policies"][0]["sha256"]))
    assert expected["return_mean"] == selection["policies"][0]["return_mean"]  # deterministic
