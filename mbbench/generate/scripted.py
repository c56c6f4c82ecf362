"""Stages 1 and 2 of a scripted task (TriFinger): controller files instead of training.

*Train* writes each of the recipe's behaviours (:class:`~mbbench.tasks.Behaviour`) as a
controller parameter file, ``controllers/<name>.json`` in the task's work folder; the flat
observation layout it records comes from one env, so loading a controller needs no simulator.

*Select* measures every behaviour, the floor's included, as a behaviour policy (controller plus
the recipe's collection noise) on ``select_episodes`` episodes from ``CONFIRM_SEED`` (the same
episodes for every behaviour, so their differences are not the cube's start poses). The scale
runs from the floor behaviour (0) to the best collected one (1). A scripted behaviour's tier is
its author's claim: the select stage assigns nothing, it records how far each behaviour holds
its tier (``tiers_met``, ``tiers_apart``), as a learned task's selection does. Results are
cached in ``confirm.json`` by sha256 and protocol, so a killed stage resumes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mbbench.errors import MbbenchError
from mbbench.generate.confirm import (
    CACHE,
    ConfirmJob,
    cached_measurements,
    measure,
    measurement_protocol,
)
from mbbench.generate.envs import make_env
from mbbench.generate.policy_io import file_sha256
from mbbench.generate.selection import tier_record
from mbbench.generate.trifinger_controller import ControllerParams, write_controller
from mbbench.tasks import FLOOR_TIER, Behaviour, get_task

FLOOR_SOURCE = "floor behaviour (the recipe's, measured on the same episodes)"


def controller_path(folder: str | Path, behaviour: Behaviour) -> Path:
    return Path(folder) / "controllers" / f"{behaviour.name}.json"


def write_controllers(task_name: str, preset: str, folder: str | Path) -> list[Path]:
    """The train stage of a scripted recipe: one parameter file per behaviour (rewritten each
    time: the bytes depend only on the recipe and the env's layout)."""
    task = get_task(task_name)
    recipe = task.recipe(preset)
    env = make_env(task)
    try:
        layout = env.unwrapped.layout
    finally:
        env.close()
    paths = []
    for behaviour in recipe.behaviours:
        path = controller_path(folder, behaviour)
        write_controller(ControllerParams(**dict(behaviour.params)), path, layout)
        paths.append(path)
    return paths


def select_scripted(task_name: str, preset: str, folder: str | Path, workers: int = 1,
                    backend: str = "loky", progress: bool = False,
                    max_memory_gb: float | None = None) -> dict[str, Any]:
    """The selection record of a scripted recipe (the same shape as a learned task's)."""
    recipe = get_task(task_name).recipe(preset)
    files = {b.name: controller_path(folder, b) for b in recipe.behaviours}
    missing = [str(p) for p in files.values() if not p.is_file()]
    if missing:
        raise MbbenchError(f"{task_name}: controller files missing ({', '.join(missing)}); run "
                           "`--stage train` first")
    shas = {name: file_sha256(path) for name, path in files.items()}
    measured = _measure(task_name, preset, folder, files, shas, workers, backend, progress,
                        max_memory_gb)
    return scripted_selection(task_name, recipe.behaviours,
                              {name: measured[sha] for name, sha in shas.items()},
                              {name: str(path.with_suffix("")) for name, path in files.items()},
                              shas, measurement_protocol(recipe))


def _measure(task_name: str, preset: str, folder: str | Path, files: dict[str, Path],
             shas: dict[str, str], workers: int, backend: str, progress: bool,
             max_memory_gb: float | None) -> dict[str, dict[str, Any]]:
    """Every behaviour's measurement, from the cache where its protocol matches."""
    path = Path(folder) / CACHE
    measured = cached_measurements(path, measurement_protocol(get_task(task_name).recipe(preset)))
    measure([ConfirmJob(task_name, preset, str(files[name].with_suffix("")), sha)
             for name, sha in shas.items() if sha not in measured], measured, path, "behaviour",
            workers, backend, progress, max_memory_gb)
    return measured


def scripted_selection(task_name: str, behaviours: tuple[Behaviour, ...],
                       measured: dict[str, dict[str, Any]], weights: dict[str, str],
                       shas: dict[str, str], protocol: dict[str, Any]) -> dict[str, Any]:
    """Place the measured behaviours on the tier scale and check each against its tier.

    ``measured[name]`` holds ``return_mean``, ``return_std`` and, where the env reports one,
    ``success_rate``. Labels follow the recipe's order of collected behaviours."""
    floors = [b for b in behaviours if b.tier == FLOOR_TIER]
    collected = [b for b in behaviours if b.tier != FLOOR_TIER]
    if len(floors) != 1 or not collected:
        raise MbbenchError(f"{task_name}: a scripted recipe needs one floor behaviour and at "
                           f"least one collected one, got {len(floors)} and {len(collected)}")
    floor = measured[floors[0].name]["return_mean"]
    best = max(measured[b.name]["return_mean"] for b in collected)
    span = best - floor if best > floor else 1.0
    policies = []
    for label, behaviour in enumerate(collected):
        result = measured[behaviour.name]
        policies.append({
            "label": label, "tier": behaviour.tier, "controller": behaviour.name,
            "seed": 0, "step": 0,
            "return_mean": result["return_mean"], "return_std": result["return_std"],
            **({"success_rate": result["success_rate"]} if "success_rate" in result else {}),
            "fraction": round(float((result["return_mean"] - floor) / span), 6),
            "weights": weights[behaviour.name], "sha256": shas[behaviour.name],
            "policy_id": f"{task_name}-scripted-{behaviour.name}"})
    floor_result = measured[floors[0].name]
    return {
        "policies": policies,
        "scale": {"floor": floor, "best": best, "floor_source": FLOOR_SOURCE},
        "floor_behaviour": {"controller": floors[0].name, "return_mean": floor,
                            "return_std": floor_result["return_std"],
                            **({"success_rate": floor_result["success_rate"]}
                               if "success_rate" in floor_result else {})},
        **tier_record([(p["tier"], p["fraction"]) for p in policies]),
        "reevaluated": {**protocol, "evaluated_as": "controller + N(0, sigma) collection noise"},
    }
