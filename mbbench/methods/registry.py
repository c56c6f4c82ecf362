"""The registry of clustering methods: built-ins, entry points, and classes registered at run
time.

The registry imports no method module at import time and no method module imports it: the
built-in methods are listed below as ``module:Class`` references and loaded on first use exactly
like a third-party plugin, which another package declares in its pyproject.toml::

    [project.entry-points."mbbench.methods"]
    my-method = "my_package.module:MyMethod"

A script or notebook registers a class directly with :func:`register_method` (a decorator).
"""

from __future__ import annotations

import contextlib
import importlib
from collections.abc import Iterator
from importlib.metadata import entry_points
from typing import Any

from mbbench.errors import MbbenchError
from mbbench.methods.base import ClusteringMethod

ENTRY_POINT_GROUP = "mbbench.methods"
#: The built-in methods, in the order the board's columns show them (the given-K baselines,
#: then those that estimate K, the paper's method last).
BUILTIN_METHODS = {
    "kmeans-actions": "mbbench.baselines.kmeans:KMeansActions",
    "kmeans-transitions": "mbbench.baselines.kmeans:KMeansTransitions",
    "kmeans-taat": "mbbench.baselines.kmeans:KMeansTAAT",
    "pg-kmeans": "mbbench.baselines.pg_kmeans:PGKMeans",
    "dbscan-taat": "mbbench.baselines.dbscan:DBSCANTAAT",
    "gmm-bic-taat": "mbbench.baselines.gmm_bic:GMMBICTAAT",
    "hdbscan-taat": "mbbench.baselines.hdbscan_taat:HDBSCANTAAT",
    "pg-kmeans-refined": "mbbench.methods.pg_kmeans_refined:PGKMeansRefined",
    "behaviour-aware": "mbbench.methods.behaviour_aware.method:BehaviourAware",
    "behaviour-aware-refined": "mbbench.methods.behaviour_aware.refined:BehaviourAwareRefined",
}
_REGISTRY: dict[str, type[ClusteringMethod]] = {}
_SOURCES: dict[str, str] = {}
_BROKEN: dict[str, str] = {}  # entry points that failed to load: name -> reason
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


def _import_reference(reference: str) -> Any:
    module, _, attribute = reference.partition(":")
    return getattr(importlib.import_module(module), attribute)


def _load() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for name, reference in BUILTIN_METHODS.items():
        cls = register_method(_import_reference(reference))
        if cls.name != name:
            raise MbbenchError(f"built-in {reference} is named {cls.name!r}, listed as {name!r}")
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
        except Exception as exc:  # a broken third-party plugin must not break mbbench
            _BROKEN[ep.name] = f"entry point {ep.value} failed to load: {exc}"
            continue
        if isinstance(obj, type) and issubclass(obj, ClusteringMethod):
            register_method(obj)
            dist = getattr(ep, "dist", None)
            _SOURCES[obj.name] = f"entry point {ep.value}" + (f" ({dist.name})" if dist else "")


def rediscover() -> None:
    """Load the built-ins and the entry points again (after installing a plugin package)."""
    global _loaded
    _loaded = False
    _BROKEN.clear()
    _load()


def broken_plugins() -> dict[str, str]:
    """Entry points that failed to load, with the reason (shown by ``mbbench methods``)."""
    _load()
    return dict(_BROKEN)


@contextlib.contextmanager
def isolated_registry() -> Iterator[None]:
    """Whatever is registered or discovered inside the block is forgotten after it (for tests
    and notebooks); the registry is as it was before."""
    global _loaded
    available_methods()
    saved = dict(_REGISTRY), dict(_SOURCES), dict(_BROKEN)
    try:
        yield
    finally:
        for table, before in zip((_REGISTRY, _SOURCES, _BROKEN), saved, strict=True):
            table.clear()
            table.update(before)
        _loaded = True


def available_methods() -> dict[str, type[ClusteringMethod]]:
    """Every registered method by name, built-ins and entry points included."""
    _load()
    return dict(sorted(_REGISTRY.items()))


def current_revision(name: str) -> int:
    """The registered method's ``revision`` (0 for the oracle and unregistered names: their
    rows have nothing newer to be measured against)."""
    cls = available_methods().get(name)
    return cls.revision if cls is not None else 0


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
