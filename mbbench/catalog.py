"""Resolve a dataset name to :class:`Trajectories`: local Minari datasets and built-in toys.

Built-in toy datasets need no generation: ``toy`` (alias of ``mbbench/toy/default-mixed-v0``),
``toy-imbalanced`` and ``toy-noisy`` are rebuilt deterministically on request, in milliseconds;
so is ``toy-tiered`` (``mbbench/toy/tiered-mixed-v0``), the downstream toy, where the experts'
data teach a better policy than the whole mix. A local Minari dataset with the same id takes
precedence.
"""

from __future__ import annotations

from mbbench import storage
from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.generate.derive import derive, parse_point, point_id
from mbbench.generate.toy import ToyConfig, make_toy_dataset
from mbbench.tasks import VARIANTS

#: The downstream toy: tiers along one axis, 20 episodes per behaviour.
TIERED_TOY = ToyConfig(layout="tiered", separation=0.5, episodes_per_behaviour=20, seed=4)
#: id -> (config, preset, variant) of every built-in toy.
TOY_IDS = {f"mbbench/toy/default-{variant}-v0": (ToyConfig(), "default", variant)
           for variant in VARIANTS} | {
    "mbbench/toy/tiered-mixed-v0": (TIERED_TOY, "tiered", "mixed")}
ALIASES = {"toy": "mbbench/toy/default-mixed-v0", "toy-tiered": "mbbench/toy/tiered-mixed-v0"} | {
    f"toy-{variant}": f"mbbench/toy/default-{variant}-v0" for variant in VARIANTS
}


def canonical_id(name: str) -> str:
    """The full id behind an alias (``toy`` -> ``mbbench/toy/default-mixed-v0``)."""
    return ALIASES.get(name, name)


def builtin_ids() -> list[str]:
    return list(TOY_IDS)


def load_dataset(name: str, verify: bool = False) -> Trajectories:
    """Load a local Minari dataset by id, or build a built-in toy dataset, or derive a sweep
    point ``<id>@<sweep>=<value>`` from one (:mod:`mbbench.generate.derive`)."""
    point = parse_point(name)
    if point is not None:
        base, sweep, value = point
        return derive(load_dataset(base, verify), sweep, value).with_metadata(
            id=point_id(canonical_id(base), sweep, value))
    dataset_id = canonical_id(name)
    if storage.exists(dataset_id):
        return storage.load_dataset(dataset_id, verify=verify)
    if dataset_id in TOY_IDS:
        config, preset, variant = TOY_IDS[dataset_id]
        return make_toy_dataset(config, variant).with_metadata(id=dataset_id, preset=preset)
    known = ", ".join(storage.list_datasets("mbbench/") + list(ALIASES)) or "none"
    raise MbbenchError(f"unknown dataset {name!r}; available: {known}")


def resolve_many(spec: str) -> list[str]:
    """Expand ``a,b`` and ``all`` (every local mbbench dataset) to a list of ids."""
    names = [part.strip() for part in spec.split(",") if part.strip()]
    if not names:
        raise MbbenchError("no dataset given")
    ids: list[str] = []
    for name in names:
        if name == "all":
            local = storage.list_datasets("mbbench/")
            if not local:
                raise MbbenchError(
                    f"'all' found no local datasets under {storage.datasets_root()}; "
                    "generate some or name a built-in one (toy, toy-imbalanced, toy-noisy)"
                )
            ids.extend(local)
        else:
            ids.append(canonical_id(name))
    return list(dict.fromkeys(ids))
