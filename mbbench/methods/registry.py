"""The registry of clustering methods: in-tree ones by decorator, others by entry point.

Another package makes its methods available by declaring, in its pyproject.toml::

    [project.entry-points."mbbench.methods"]
    my-method = "my_package.module:MyMethod"
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Any

from mbbench.errors import MbbenchError
from mbbench.methods.base import ClusteringMethod

ENTRY_POINT_GROUP = "mbbench.methods"
_BUILTIN_MODULES = (
    "mbbench.baselines.kmeans",
    "mbbench.baselines.dbscan",
    "mbbench.baselines.model_selection",
    "mbbench.methods.behaviour_aware.method",
)
_REGISTRY: dict[str, type[ClusteringMethod]] = {}
_SOURCES: dict[str, str] = {}
_loaded = False


def register_method(cls: type[ClusteringMethod]) -> type[ClusteringMethod]:
    """Class decorator: add a :class:`ClusteringMethod` subclass to the registry."""
    if not (isinstance(cls, type) and issubclass(cls, ClusteringMethod)):
        raise TypeError(f"{cls!r} is not a ClusteringMethod subclass")
    if not cls.name:
        raise MbbenchError(f"{cls.__name__} has no `name`; set name = 'my-method'")
    existing = _REGISTRY.get(cls.name)
    if existing is not None and existing.__qualname__ != cls.__qualname__:
        raise MbbenchError(
            f"method name {cls.name!r} is taken by {existing.__module__}.{existing.__qualname__}"
        )
    _REGISTRY[cls.name] = cls
    _SOURCES.setdefault(cls.name, _source_of(cls))
    return cls


def _source_of(cls: type) -> str:
    module = cls.__module__
    return "mbbench" if module.startswith("mbbench.") else module


def _load() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for module in _BUILTIN_MODULES:
        importlib.import_module(module)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
        except Exception as exc:  # a broken third-party plugin must not break mbbench
            _SOURCES[ep.name] = f"entry point {ep.value} (failed to load: {exc})"
            continue
        if isinstance(obj, type) and issubclass(obj, ClusteringMethod):
            register_method(obj)
            dist = getattr(ep, "dist", None)
            _SOURCES[obj.name] = f"entry point {ep.value}" + (f" ({dist.name})" if dist else "")


def available_methods() -> dict[str, type[ClusteringMethod]]:
    """Every registered method by name, built-ins and entry points included."""
    _load()
    return dict(sorted(_REGISTRY.items()))


def get_method(name: str) -> type[ClusteringMethod]:
    methods = available_methods()
    if name not in methods:
        raise MbbenchError(f"unknown method {name!r}; registered: {', '.join(methods)}")
    return methods[name]


def make_method(name: str, params: dict[str, Any] | None = None) -> ClusteringMethod:
    """Instantiate a registered method with the given hyperparameters."""
    cls = get_method(name)
    try:
        return cls(**(params or {}))
    except TypeError as exc:
        raise MbbenchError(f"method {name!r}: bad hyperparameters ({exc})") from exc


def describe_methods() -> list[dict[str, Any]]:
    """Name, track, hyperparameters and source of every method, for `mbbench methods`."""
    rows = []
    for name, cls in available_methods().items():
        rows.append({
            "name": name,
            "track": "given-k" if cls.needs_k else "estimates-k",
            "params": cls.param_defaults(),
            "source": _SOURCES.get(name, _source_of(cls)),
            "summary": (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else "",
        })
    return rows
