"""``mbbench generate``: train -> select -> collect -> mix, resumable, for one or many tasks.

Work files live under ``<workdir>/<preset>/<task>/`` (default workdir ``runs/generate``, or
``$MBBENCH_WORKDIR``)::

    train/seed-<s>/   one training run (see ``train``)
    controllers/      a scripted task's behaviours instead (see ``scripted``)
    select.json       the six chosen policies (see ``selection``)
    collect/          behaviour-<label>.npz + .json (see ``collect``)
    mix.json          which inputs produced which stored datasets (see ``mix``)

Every stage skips what is finished and resumes what is half done, so rerunning the same
command after an interruption completes the work. ``--from-zoo`` replaces train + select by the
published policies; ``--export-zoo`` copies the selected policies into a zoo and, once mixed,
the datasets' hashes into the zoo's ``datasets.json``; ``--record-rebuild`` records a
``--from-zoo`` build whose bytes match no published version as a rebuild of the current one
(see ``manifest``). Seeds and tasks fan out through the project's joblib runner.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mbbench.atomic import read_json, write_json_atomic
from mbbench.errors import MbbenchError
from mbbench.generate import manifest
from mbbench.generate.collect import CollectJob, collect_behaviour, is_collected, record_path
from mbbench.generate.confirm import confirm_returns
from mbbench.generate.envs import make_env
from mbbench.generate.mix import format_collected_tiers, mix_task
from mbbench.generate.scripted import select_scripted, write_controllers
from mbbench.generate.selection import (
    Checkpoint,
    format_selection,
    past_warm_up,
    select_policies,
    tier_floor,
)
from mbbench.generate.start_plan import matched_start_seeds
from mbbench.generate.train import TrainJob, read_progress, train_seed
from mbbench.generate.zoo import export_to_zoo, selection_from_zoo
from mbbench.parallel import completed, run_parallel
from mbbench.provenance import GENERATOR_PACKAGES, machine, package_versions
from mbbench.tasks import TASKS, check_preset, get_task

STAGES = ("train", "select", "collect", "mix")


def default_workdir() -> Path:
    return Path(os.environ.get("MBBENCH_WORKDIR", "runs/generate"))


def generation_tasks(spec: str, preset: str = "standard") -> list[str]:
    """Task names from ``hopper``, ``hopper,door`` or ``all`` (every simulated task that has
    ``preset``: TriFinger has no smoke or paper preset, the others no pair)."""
    simulated = [name for name, task in TASKS.items()
                 if task.domain != "toy" and preset in task.recipes]
    names = simulated if spec == "all" else [s.strip() for s in spec.split(",") if s.strip()]
    tasks = [get_task(n).name for n in names]
    if "toy" in tasks:
        raise MbbenchError("the toy task is not generated: its datasets are built on the fly "
                           "(`mbbench info toy`)")
    return tasks


@dataclass
class Generation:
    """One ``generate`` call's settings and where its work files go."""

    tasks: Sequence[str]
    preset: str
    stage: str = "all"
    workers: int = 1
    backend: str = "loky"
    from_zoo: Path | None = None
    export_zoo: Path | None = None
    workdir: Path = field(default_factory=default_workdir)
    progress: bool = True
    max_memory_gb: float | None = None  # stop a job whose worker passes this resident memory
    record_rebuild: bool = False  # publish a --from-zoo build with new bytes as a rebuild

    def __post_init__(self) -> None:
        check_preset(self.preset)
        if self.stage != "all" and self.stage not in STAGES:
            raise MbbenchError(f"unknown stage {self.stage!r}; known: all, {', '.join(STAGES)}")
        if self.from_zoo is not None and self.stage in ("train", "select"):
            raise MbbenchError(f"--from-zoo replaces the train and select stages; "
                               f"--stage {self.stage} makes no sense with it")
        if self.record_rebuild and (self.from_zoo is None or self.export_zoo is not None):
            raise MbbenchError("--record-rebuild records a rebuild of a zoo's datasets: it needs "
                               "--from-zoo and cannot go with --export-zoo")
        self.workdir = Path(self.workdir).resolve()

    def folder(self, task: str) -> Path:
        return self.workdir / self.preset / task

    def runs(self, stage: str) -> bool:
        if self.from_zoo is not None and stage in ("train", "select"):
            return False
        return self.stage in ("all", stage)


def generate(gen: Generation, report=print) -> dict[str, dict[str, str]]:
    """Run the requested stages for every task; return ``{task: {dataset id: sha256}}``."""
    for task in gen.tasks:
        make_env(get_task(task)).close()  # an env that cannot build fails before any work
    if gen.runs("train"):
        _train(gen)
    outputs: dict[str, dict[str, str]] = {}
    for task in gen.tasks:
        if gen.runs("select"):
            _select(gen, task, report)
        elif gen.from_zoo is not None and gen.stage in ("all", "collect"):
            selection = selection_from_zoo(gen.from_zoo, task, gen.preset)
            write_json_atomic(gen.folder(task) / "select.json", selection)
            report(f"{task}: policies from {selection['source']}")
        if gen.export_zoo is not None:
            selection = _read_selection(gen, task)
            path = export_to_zoo(selection, task, gen.preset,
                                 get_task(task).recipe(gen.preset).algorithm, gen.export_zoo)
            report(f"{task}: policies exported to {path}")
    if gen.runs("collect"):
        _collect(gen)
    if gen.runs("mix"):
        for task in gen.tasks:
            outputs[task] = _mix(gen, task)
            for dataset, sha in outputs[task].items():
                report(f"{dataset}  sha256 {sha}")
            if gen.record_rebuild:
                for dataset, original in record_rebuilds(
                        outputs[task], gen.from_zoo / manifest.FILENAME).items():
                    what = ("its first version" if original is None
                            else "an equivalent build of it" if original == dataset
                            else f"this machine's rebuild of {original}")
                    report(f"{dataset}: recorded in {gen.from_zoo / manifest.FILENAME} as "
                           f"{what}")
            elif gen.from_zoo is not None:
                for line in unpublished(outputs[task], gen.from_zoo / manifest.FILENAME):
                    report(line)
            held = read_json(gen.folder(task) / "mix.json").get("collected_tiers")
            if held is not None:
                report(f"{task}: {format_collected_tiers(held)}")
            if gen.export_zoo is not None:
                entries = manifest.read_manifest()
                path = manifest.update_manifest({i: entries[i] for i in outputs[task]},
                                                gen.export_zoo / manifest.FILENAME)
                report(f"{task}: dataset hashes added to {path}")
    return outputs


def unpublished(outputs: dict[str, str], zoo_manifest: Path) -> list[str]:
    """Warnings for datasets rebuilt from a zoo whose bytes match none of its published
    versions, naming the two things that decide the bytes: the simulator stack (pinned in
    ``pyproject.toml``; MuJoCo 4.1 steps differently from 4.0.1) and the kernel set torch
    picks for the CPU (see :func:`~mbbench.provenance.machine`)."""
    entries = manifest.read_manifest(zoo_manifest)
    published = {entry["sha256"] for entry in entries.values()}
    local = manifest.read_manifest()
    stack = ", ".join(f"{name} {v}" for name, v in package_versions(GENERATOR_PACKAGES).items())
    here = machine()["torch_cpu_capability"]
    warnings = []
    for dataset, sha in outputs.items():
        if sha in published:
            continue
        if "equivalent_to" in local.get(dataset, {}):
            warnings.append(f"{dataset}: other bytes than the published ones, equivalent to them "
                            "by their fingerprints, so stored under the published id (rows "
                            "record these bytes' sha256); --record-rebuild lists them with it")
            continue
        name = manifest.split_version(dataset)[0]
        built = sorted({e.get("built_on", {}).get("torch_cpu_capability", "unrecorded")
                        for i, e in manifest.current_entries(entries).items()
                        if manifest.split_version(i)[0] == name})
        if not built:
            warnings.append(f"{dataset}: no version of it is published in {zoo_manifest}; "
                            "--record-rebuild publishes this build as its first version")
            continue
        warnings.append(f"warning: {dataset} matches no dataset published in {zoo_manifest}, so "
                        f"it got a new version. Installed: {stack} (pyproject.toml pins the "
                        f"zoo's); torch CPU kernels here: {here}, the published one's: "
                        f"{', '.join(built)}. If the stack matches, "
                        "--record-rebuild publishes it as this machine's rebuild")
    return warnings


def record_rebuilds(outputs: dict[str, str], zoo_manifest: Path) -> dict[str, str | None]:
    """Publish the datasets of ``outputs`` whose bytes match no version in ``zoo_manifest``: an
    equivalent build in its version's ``equivalent_builds`` (sha256, machine, stack), any other
    as a rebuild of its current version with the machine and simulator stack that built it, and
    a dataset with no published version at all (the fresh suite's, first built from the zoo's
    policies) as its first version, with the same record; return {id: the id it rebuilds,
    itself for an equivalent build, None for a first version}. Their entries come from the
    local manifest."""
    entries = manifest.read_manifest(zoo_manifest)
    published = {entry["sha256"] for entry in entries.values()}
    local = manifest.read_manifest()
    stack = package_versions(GENERATOR_PACKAGES)
    rebuilds, originals = {}, {}
    for dataset, sha in outputs.items():
        if sha in published:
            continue
        if "equivalent_to" in local[dataset]:
            builds = [b for b in entries[dataset].get("equivalent_builds", [])
                      if b["sha256"] != sha]
            build = {"sha256": sha, "built_on": local[dataset].get("built_on"), "stack": stack}
            rebuilds[dataset] = {**entries[dataset], "equivalent_builds": [*builds, build]}
            originals[dataset] = dataset
            continue
        original = manifest.current_version(entries, manifest.split_version(dataset)[0])
        # update_manifest drops the local entry's superseded_by and sets the rebuild's own
        record = {**local[dataset], "stack": stack}
        rebuilds[dataset] = record if original is None else {**record, "rebuild_of": original}
        originals[dataset] = original
    if rebuilds:
        manifest.update_manifest(rebuilds, zoo_manifest)
    return originals


def _train(gen: Generation) -> None:
    for task in gen.tasks:  # a scripted recipe's "training" is writing its controller files
        if get_task(task).recipe(gen.preset).scripted:
            write_controllers(task, gen.preset, gen.folder(task))
    jobs = [TrainJob(task, gen.preset, seed, str(gen.folder(task) / "train" / f"seed-{seed}"),
                     progress=gen.progress and gen.workers == 1)
            for task in gen.tasks for seed in range(get_task(task).recipe(gen.preset).n_seeds)]
    for _ in completed(run_parallel(train_seed, jobs, workers=gen.workers, backend=gen.backend,
                                    progress=gen.progress, desc="train seeds",
                                    max_memory_gb=gen.max_memory_gb),
                       "train", lambda job: f"{job.task} seed {job.seed}"):
        pass


def _select(gen: Generation, task: str, report) -> dict:
    recipe = get_task(task).recipe(gen.preset)
    if recipe.scripted:
        selection = select_scripted(task, gen.preset, gen.folder(task), gen.workers,
                                    gen.backend, gen.progress, gen.max_memory_gb)
        write_json_atomic(gen.folder(task) / "select.json", selection)
        report(f"{task} ({gen.preset}): scripted behaviour policies\n"
               + format_selection(selection))
        return selection
    checkpoints = []
    for seed in range(recipe.n_seeds):
        directory = gen.folder(task) / "train" / f"seed-{seed}"
        record = read_progress(directory)
        if (record is None or not record.get("done")
                or record.get("train_steps", recipe.train_steps) < recipe.train_steps):
            raise MbbenchError(f"{task}: seed {seed} has not finished training the recipe's "
                               f"{recipe.train_steps:,} steps ({directory}); run `--stage "
                               "train` first")
        checkpoints += [Checkpoint(seed, c["step"], c["return_mean"], c["return_std"],
                                   str(directory / c["weights"]), c["sha256"])
                        for c in record["checkpoints"]]
    checkpoints = past_warm_up(checkpoints, recipe.learning_starts)
    reevaluated = None
    if recipe.select_episodes:
        checkpoints, reevaluated = confirm_returns(checkpoints, task, gen.preset,
                                                   gen.folder(task), gen.workers, gen.backend,
                                                   gen.progress, gen.max_memory_gb)
    floor, floor_source = tier_floor(get_task(task), checkpoints)
    selection = select_policies(checkpoints, task, recipe.algorithm, floor, floor_source)
    if reevaluated is not None:
        selection["reevaluated"] = reevaluated
    write_json_atomic(gen.folder(task) / "select.json", selection)
    normalised = get_task(task).normalised_score if get_task(task).ref_expert else None
    report(f"{task} ({gen.preset}): selected behaviour policies\n"
           + format_selection(selection, normalised))
    return selection


def _read_selection(gen: Generation, task: str) -> dict:
    path = gen.folder(task) / "select.json"
    if not path.is_file():
        raise MbbenchError(f"{task}: no selection at {path}; run `--stage select` first "
                           "(or use --from-zoo)")
    return json.loads(path.read_text())


def _collect_jobs(gen: Generation, task: str, selection: dict) -> list[CollectJob]:
    plan = _start_plan(gen, task, len(selection["policies"]))
    return [CollectJob(task, gen.preset, p["label"], p["weights"], p["sha256"],
                       str(gen.folder(task) / "collect" / f"behaviour-{p['label']}.npz"),
                       progress=gen.progress and gen.workers == 1,
                       seeds=() if plan is None else tuple(plan[p["label"]]))
            for p in selection["policies"]]


def _start_plan(gen: Generation, task: str, n_behaviours: int) -> list[list[int]] | None:
    """The recipe's matched start plan (None: seeds from the stride), made once per task
    folder (a reset per seed) and read back by the later stages."""
    recipe = get_task(task).recipe(gen.preset)
    if not recipe.matched_starts:
        return None
    inputs = {"covariate": recipe.matched_starts, "first_seed": recipe.collect_seed,
              "behaviours": n_behaviours, "episodes": recipe.episodes_per_policy}
    path = gen.folder(task) / "start-plan.json"
    cached = read_json(path) if path.is_file() else {}
    if cached.get("inputs") == inputs:
        return cached["seeds"]
    seeds = matched_start_seeds(get_task(task), recipe.matched_starts, recipe.collect_seed,
                                n_behaviours, recipe.episodes_per_policy).tolist()
    write_json_atomic(path, {"inputs": inputs, "seeds": seeds})
    return seeds


def _collect(gen: Generation) -> None:
    jobs = [job for task in gen.tasks
            for job in _collect_jobs(gen, task, _read_selection(gen, task))]
    for _ in completed(run_parallel(collect_behaviour, jobs, workers=gen.workers,
                                    backend=gen.backend, progress=gen.progress,
                                    desc="collect behaviours", max_memory_gb=gen.max_memory_gb),
                       "collect", lambda job: f"{job.task} behaviour {job.label}"):
        pass


def _mix(gen: Generation, task: str) -> dict[str, str]:
    selection = _read_selection(gen, task)
    jobs = _collect_jobs(gen, task, selection)
    records = []
    for job in jobs:
        if not is_collected(job):
            raise MbbenchError(f"{task}: behaviour {job.label} not collected for the current "
                               f"selection ({job.out}); run `--stage collect` first")
        records.append(json.loads(record_path(job.out).read_text()))
    zoos = [z / manifest.FILENAME for z in (gen.from_zoo, gen.export_zoo) if z is not None]
    return mix_task(task, gen.preset, selection, records, [Path(j.out) for j in jobs],
                    gen.folder(task) / "mix.json", zoos or _committed_manifest())


def _committed_manifest() -> list[Path]:
    """The checkout's ``zoo/datasets.json``, whose versions a regeneration continues."""
    path = Path(__file__).resolve().parents[2] / "zoo" / manifest.FILENAME
    return [path] if path.is_file() else []
