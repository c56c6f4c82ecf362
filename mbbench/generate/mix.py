"""Stage 4, mix: the behaviours' rollouts -> the mixed, imbalanced and noisy datasets.

``mixed`` holds every collected episode in one seeded random order (so that no method can read
the behaviour off the position of an episode); ``imbalanced`` and ``noisy`` are built from it by
``variants`` with their own seeded generators. Each is stored as the Minari dataset
``mbbench/<task>/<preset>-<variant>-v0`` with the ground-truth labels, the selection table, the
recipe, the software versions and every episode's reset seed in its metadata, and its sha256
goes into ``datasets.json``. ``mix.json`` in the work folder records which collected inputs
produced which outputs, so rerunning skips datasets that are already in place.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from mbbench import storage
from mbbench.atomic import read_json, write_json_atomic
from mbbench.d4rl_io import read_d4rl_file
from mbbench.data import Trajectories
from mbbench.generate import manifest
from mbbench.generate.collect import first_episode_seed
from mbbench.generate.envs import register_task_envs
from mbbench.generate.selection import tier_check
from mbbench.generate.start_plan import seed_pool
from mbbench.generate.variants import build_variant, imbalanced_shares
from mbbench.provenance import GENERATOR_PACKAGES, git_commit, machine, package_versions
from mbbench.tasks import MIX_SEED, TIER_TARGETS, VARIANTS, Recipe, dataset_name, get_task


def mix_task(task_name: str, preset: str, selection: dict, collected: list[dict],
             npz_paths: list[Path], record_file: Path,
             reference_manifests: Sequence[Path] = ()) -> dict[str, str]:
    """Build and store the three variants unless ``record_file`` shows they are in place.

    Each variant's id gets the version its bytes have in the local manifest or in
    ``reference_manifests`` (the committed ``zoo/datasets.json``), or the next free one."""
    inputs = [c["sha256"] for c in collected]
    if _up_to_date(record_file, inputs):
        return read_json(record_file)["outputs"]
    known = [manifest.read_manifest()] + [manifest.read_manifest(p) for p in reference_manifests]
    task = get_task(task_name)
    register_task_envs(task)  # the env spec goes into the Minari metadata
    parts = [read_d4rl_file(p) for p in npz_paths]
    recipe = get_task(task_name).recipe(preset)
    seeds = np.concatenate([np.asarray(c["episode_seeds"]) if "episode_seeds" in c else
                            first_episode_seed(c["label"], recipe.collect_seed,
                                               recipe.seed_stride) + np.arange(c["n_episodes"])
                            for c in collected])
    joined = Trajectories.concatenate(parts, metadata=_metadata(task_name, preset, selection))
    held = collected_tiers(joined, selection)
    joined = joined.with_metadata(collected_tiers=held)
    order = np.random.default_rng([MIX_SEED, len(VARIANTS)]).permutation(joined.n_episodes)
    mixed = joined.select_episodes(order)
    seeds = seeds[order]
    outputs = {}
    for index, variant in enumerate(VARIANTS):
        data = build_variant(mixed, variant, np.random.default_rng([MIX_SEED, index]),
                             imbalanced_shares([p["tier"] for p in selection["policies"]]))
        kept = np.asarray(data.metadata.get("source_episodes", np.arange(mixed.n_episodes)))
        data = data.with_metadata(episode_seeds=seeds[kept].tolist())
        target, sha = store_versioned(
            data, dataset_name(task_name, preset, variant), known,
            _description(task_name, preset, variant, selection),
            {"task": task_name, "preset": preset, "variant": variant,
             **tier_summary(selection, held), "built_on": machine()})
        outputs[target] = sha
    write_json_atomic(record_file, {"inputs": inputs, "outputs": outputs,
                                    "collected_tiers": held})
    return outputs


def collected_tiers(data: Trajectories, selection: dict) -> dict[str, Any]:
    """Do the tiers hold in the data? Each behaviour's mean collected return (the actor plus
    the collection noise: what a downstream learner sees), ordered and gapped on the
    selection's tier scale as :func:`~mbbench.generate.selection.tier_check` demands."""
    means = data.summary()["mean_return_per_label"]
    scale = selection["scale"]
    span = scale["best"] - scale["floor"] if scale["best"] > scale["floor"] else 1.0
    by_tier = {tier: [means[p["label"]] for p in selection["policies"] if p["tier"] == tier]
               for tier in TIER_TARGETS}
    check = tier_check(by_tier, span)
    return {**check, "mean_return_per_label": {int(k): float(v) for k, v in means.items()}}


def store_versioned(data: Trajectories, name: str, known: Sequence[dict[str, Any]],
                    description: str, entry: dict[str, Any]) -> tuple[str, str]:
    """Store ``data`` as ``name-vN``, N the version its bytes have in the ``known`` manifests;
    bytes of its own go under the published version they are equivalent to (by the
    fingerprints), else the next free N. Records it in the local manifest (an equivalent build
    with ``equivalent_to``, the published bytes' sha256); returns (id, sha256)."""
    sha = data.sha256()
    target = f"{name}-v{manifest.version_for(name, sha, known)}"
    if not any(e.get("sha256") == sha for entries in known for e in entries.values()):
        published = manifest.equivalent_version(data, name, known)
        if published is not None:
            target = published
            published_sha = next(e[published]["sha256"] for e in known if published in e)
            entry = {**entry, "equivalent_to": published_sha}
    storage.save_dataset(data, target, overwrite=True, description=description)
    summary = storage.read_summary(target)
    manifest.update_manifest({target: manifest.manifest_entry(target, summary, entry)})
    return target, summary["sha256"]


def _up_to_date(record_file: Path, inputs: list[str]) -> bool:
    if not record_file.is_file():
        return False
    record = read_json(record_file)
    if record.get("inputs") != inputs:
        return False
    outputs = record.get("outputs", {})
    return len(outputs) == len(VARIANTS) and all(
        storage.exists(i) and storage.read_summary(i)["sha256"] == sha
        for i, sha in outputs.items())


def tier_summary(selection: dict, held: dict[str, Any]) -> dict[str, Any]:
    """What the manifest (and so the leaderboard's top) says about a dataset's tiers."""
    return {"tiers_met": selection.get("tiers_met"),
            "tiers_separated": selection.get("tiers_separated"),
            "collected_tiers": {k: held[k] for k in ("ordered", "apart", "gaps")}}


def _metadata(task_name: str, preset: str, selection: dict) -> dict[str, Any]:
    task = get_task(task_name)
    recipe = task.recipe(preset)
    # policies from a zoo name the algorithm that trained them, which a later recipe may not
    # share (Ant's zoo holds PPO policies while its recipe trains SAC)
    trained_by = selection["policies"][0].get("algorithm", recipe.algorithm)
    return {
        "task": task.name, "env_id": task.env_id, "domain": task.domain, "preset": preset,
        "algorithm": (f"{'scripted controllers' if recipe.scripted else 'SB3 ' + trained_by}, "
                      f"{len(selection['policies'])} behaviour policies, "
                      f"N(0, {recipe.exploration_sigma:g}) exploration noise"),
        "policies": selection["policies"],
        "selection": {k: v for k, v in selection.items() if k != "policies"},
        "recipe": asdict(recipe),
        "collection": {**_seed_source(recipe, selection),
                       "sigma": recipe.exploration_sigma, "noise": "N(0, sigma) per episode "
                       "from default_rng(episode seed), clipped to the action box"},
        "reference_scores": {"random": task.ref_random, "expert": task.ref_expert,
                             "source": task.ref_source},
        "env_notes": task.notes,
        "versions": package_versions(GENERATOR_PACKAGES),
        "git_commit": git_commit(),
    }


def _seed_source(recipe: Recipe, selection: dict) -> dict[str, Any]:
    """Where the episode seeds come from (each episode's own: ``episode_seeds``)."""
    if recipe.matched_starts:
        pool = seed_pool(recipe.collect_seed, len(selection["policies"]),
                         recipe.episodes_per_policy)
        return {"matched_starts": recipe.matched_starts,
                "seed_pool": [int(pool[0]), int(pool[-1]) + 1]}
    return {"first_episode_seed_per_label": [
        first_episode_seed(p["label"], recipe.collect_seed, recipe.seed_stride)
        for p in selection["policies"]]}


def _description(task_name: str, preset: str, variant: str, selection: dict) -> str:
    tiers = [p["tier"] for p in selection["policies"]]
    counts = ", ".join(f"{tiers.count(t)} {t}" for t in TIER_TARGETS if t in tiers)
    return (f"mbbench {variant} dataset of task {task_name} ({preset} preset): {len(tiers)} "
            f"behaviour policies ({counts}) with ground-truth labels")


def format_collected_tiers(check: dict[str, Any]) -> str:
    """One line: do the tiers hold in the data, and by how much (loud when they do not)."""
    gaps = ", ".join(f"{g:+.3f}" for g in check["gaps"])
    if check["apart"]:
        return f"tiers hold in the collected data (gaps {gaps} of the scale)"
    kind = "are ordered but not clearly apart" if check["ordered"] else "DO NOT HOLD"
    return (f"WARNING: the tiers {kind} in the collected data: gaps {gaps} of the scale "
            "(expert-intermediate, intermediate-weak); per-label mean returns "
            + ", ".join(f"{k}: {v:.1f}" for k, v in check["mean_return_per_label"].items()))
