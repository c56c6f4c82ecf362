"""The policy zoo: selected behaviour policies as weights-only files plus ``manifest.json``.

Layout: ``<zoo>/<task>/<policy_id>.pt`` + ``.json`` and one ``<zoo>/manifest.json``::

    {"format": "mbbench-zoo-v1",
     "policies": [{"task": "hopper", "preset": "standard", "label": 0, "tier": "expert",
                   "algorithm": "PPO", "seed": 3, "step": 300032, "return_mean": ...,
                   "return_std": ..., "fraction": ..., "policy_id": ..., "path": "hopper/...",
                   "sha256": ...}, ...],
     "selections": {"hopper/standard": {scale, tier targets, tiers_met, ...}}}

``--from-zoo`` turns a zoo back into a selection, checking every file's sha256 first, so that
collection never runs a policy other than the one published.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from mbbench.atomic import atomic_path, read_json, write_json_atomic
from mbbench.errors import MbbenchError
from mbbench.generate.collect import check_policy_file
from mbbench.generate.policy_io import policy_files
from mbbench.generate.selection import SLOTS
from mbbench.tasks import get_task

FORMAT = "mbbench-zoo-v1"
MANIFEST = "manifest.json"


def read_zoo(directory: str | Path) -> dict[str, Any]:
    path = Path(directory) / MANIFEST
    if not path.is_file():
        raise MbbenchError(f"{path}: zoo manifest missing")
    return read_json(path, expect_format=FORMAT, kind="zoo manifest")


def export_to_zoo(selection: dict, task: str, preset: str, algorithm: str,
                  directory: str | Path) -> Path:
    """Copy a task's selected policies into the zoo and merge them into its manifest; the
    policies of the task's previous selection that this one does not keep are removed."""
    directory = Path(directory)
    doc = read_zoo(directory) if (directory / MANIFEST).is_file() else {
        "format": FORMAT, "policies": [], "selections": {}}
    entries = []
    for policy in selection["policies"]:
        relative = f"{task}/{policy['policy_id']}"
        for source in policy_files(policy["weights"]):
            with atomic_path(directory / (relative + source.suffix)) as tmp:
                shutil.copyfile(source, tmp)
        entries.append({**{k: v for k, v in policy.items() if k != "weights"},
                        "task": task, "preset": preset, "algorithm": algorithm,
                        "path": relative})
    replaced = [p for p in doc["policies"] if (p["task"], p["preset"]) == (task, preset)]
    doc["policies"] = [p for p in doc["policies"]
                       if (p["task"], p["preset"]) != (task, preset)] + entries
    doc["policies"].sort(key=lambda p: (p["task"], p["preset"], p["label"]))
    doc["selections"][f"{task}/{preset}"] = {k: v for k, v in selection.items()
                                             if k != "policies"}
    write_json_atomic(directory / MANIFEST, doc)
    kept = {p["path"] for p in doc["policies"]}
    for old in replaced:  # a reselection's dropped policies leave the zoo with it
        if old["path"] not in kept:
            for suffix in (".pt", ".json"):
                (directory / (old["path"] + suffix)).unlink(missing_ok=True)
    return directory / MANIFEST


def layout_size(task: str, preset: str) -> int:
    """How many behaviours a dataset of ``task`` under ``preset`` holds: six, or a scripted
    recipe's collected behaviours (two in TriFinger's ``pair`` layout)."""
    recipe = get_task(task).recipes.get(preset)
    return len(recipe.collected) if recipe is not None and recipe.scripted else len(SLOTS)


def policies_preset(task: str, preset: str, presets: list[str]) -> str:
    """The zoo preset whose policies a preset with none of its own (fresh) collects: for a
    scripted task the one with the same behaviours (TriFinger's fresh suite is the pair's
    layout, the one on the board), otherwise the standard one."""
    recipes = get_task(task).recipes
    recipe = recipes.get(preset)
    if recipe is not None and recipe.scripted:
        for candidate in presets:
            if candidate in recipes and recipes[candidate].collected == recipe.collected:
                return candidate
    return "standard" if "standard" in presets else presets[0]


def selection_from_zoo(directory: str | Path, task: str, preset: str) -> dict:
    """The selection record of ``task`` stored in the zoo, every policy file checked."""
    directory = Path(directory)
    doc = read_zoo(directory)
    policies = [p for p in doc["policies"] if p["task"] == task]
    presets = sorted({p["preset"] for p in policies})
    if not policies:
        raise MbbenchError(f"{directory}: the zoo has no policies for task {task!r}")
    source_preset = preset if preset in presets else policies_preset(task, preset, presets)
    policies = sorted((p for p in policies if p["preset"] == source_preset),
                      key=lambda p: p["label"])
    n_labels = layout_size(task, source_preset)
    if [p["label"] for p in policies] != list(range(n_labels)):
        raise MbbenchError(f"{directory}: task {task!r} needs labels 0-{n_labels - 1} in the "
                           f"zoo, found {[p['label'] for p in policies]}")
    for p in policies:
        check_policy_file(directory / p["path"], p["sha256"])
    chosen = [{**{k: v for k, v in p.items() if k not in ("path", "task", "preset")},
               "weights": str(directory / p["path"])} for p in policies]
    return {**doc["selections"].get(f"{task}/{source_preset}", {}), "policies": chosen,
            "source": f"zoo {directory} ({source_preset} preset)"}
