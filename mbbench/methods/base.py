"""The plugin contract every clustering method follows.

Like a scikit-learn estimator, a method's constructor only stores its hyperparameters under
their own names (they are the keyword arguments of ``__init__``, settable from the CLI with
``--param key=value`` and recorded with every result); all work happens in ``fit_predict``.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from mbbench.data import Trajectories
from mbbench.errors import MbbenchError
from mbbench.methods.constraints import Constraint, validate_params


class ClusteringMethod:
    """Base class of clustering methods.

    Subclasses set ``name`` and ``needs_k`` and implement :meth:`fit_predict`. ``needs_k =
    True`` puts a method on the "given K" track: the evaluator then passes the true number of
    behaviours as ``n_clusters``. Methods must draw all randomness from ``seed`` and must not
    modify ``data``.

    Optional class attributes:

    * ``parameter_constraints``: ``{hyperparameter: [constraint, ...]}`` (see
      :mod:`mbbench.methods.constraints`), checked by :meth:`validate_params` before any work:
      every subclass's ``fit_predict`` is wrapped to call it first, so no method repeats it.
    * ``runtime_params``: names of hyperparameters that cannot change the labels (an output
      folder, a device). Result rows keep them apart, out of the measurement's identity.
    * ``revision``: raised by one whenever a change alters the labels the method returns
      without adding, removing or renaming a hyperparameter (a rule rewritten, a default
      kept). Every row records the revision that made it; rows of an older revision are
      stale on the board and rerun by ``mbbench run`` and ``mbbench downstream``, as rows
      whose hyperparameter names changed already are.
    * ``extraction_method``: the registered method whose labels this one's first stage
      computes, exactly (the same seed, the hyperparameters :meth:`extraction_params` names),
      before it goes on with :meth:`continue_from_extraction`. ``mbbench run
      --reuse-extractions`` then takes that stage from the extraction method's stored row, so
      a change to the later stage costs only the later stage.
    """

    name: ClassVar[str] = ""
    needs_k: ClassVar[bool] = False
    parameter_constraints: ClassVar[dict[str, list[Constraint]]] = {}
    runtime_params: ClassVar[tuple[str, ...]] = ()
    revision: ClassVar[int] = 0
    extraction_method: ClassVar[str | None] = None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        own = cls.__dict__.get("fit_predict")
        if own is not None:
            cls.fit_predict = _validating(own)

    def fit_predict(
        self, data: Trajectories, n_clusters: int | None = None, seed: int = 0
    ) -> np.ndarray:
        """Cluster the trajectories of ``data``.

        Parameters
        ----------
        data : Trajectories
            The dataset, read-only: flat [N, ...] step arrays plus ``episode_starts``.
            Its ``labels`` are the ground truth and must not be used (the oracle track takes
            them through ``ground_truth`` instead, see :attr:`uses_ground_truth`).
        n_clusters : int or None
            The true number of behaviours when ``needs_k`` is True, else None.
        seed : int
            The seed of every random draw: the same seed gives the same labels.

        Returns
        -------
        labels : ndarray of int, shape (n_episodes,) or (n_transitions,)
            One cluster id per episode or per step; the ids themselves carry no meaning.
        """
        raise NotImplementedError

    @property
    def uses_ground_truth(self) -> bool:
        """True for an oracle-track setting: the evaluator then passes ``ground_truth=`` (the
        per-episode labels) to :meth:`fit_predict`. Never true by default."""
        return False

    def validate_params(self) -> None:
        """Check every hyperparameter against ``parameter_constraints`` (raises MbbenchError)."""
        validate_params(self.name, self.get_params(), self.parameter_constraints)

    @classmethod
    def param_defaults(cls) -> dict[str, Any]:
        """Hyperparameters and their defaults, read from the ``__init__`` signature."""
        signature = inspect.signature(cls.__init__)
        params = {}
        for pname, param in signature.parameters.items():
            if pname == "self":
                continue
            if param.kind in (param.VAR_POSITIONAL, param.VAR_KEYWORD):
                continue
            params[pname] = None if param.default is param.empty else param.default
        return params

    def get_params(self) -> dict[str, Any]:
        """Current hyperparameters (the attributes named after ``__init__``'s arguments)."""
        return {pname: getattr(self, pname) for pname in self.param_defaults()}

    def identity_params(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """(hyperparameters that shape the labels, ``runtime_params`` that cannot): result rows
        keep the second apart, out of the measurement's identity."""
        params = self.get_params()
        runtime = {k: params.pop(k) for k in self.runtime_params if k in params}
        return params, runtime

    def extraction_params(self) -> dict[str, Any]:
        """The label-shaping hyperparameters of the ``extraction_method`` run this method begins
        with (only for a method that names one)."""
        raise NotImplementedError(f"{self.name} names no extraction_method")

    def continue_from_extraction(self, data: Trajectories, extracted: np.ndarray,
                                 seed: int = 0) -> np.ndarray:
        """What ``fit_predict`` does after its first stage, given that stage's labels: the same
        labels as ``fit_predict(data, seed=seed)`` when ``extracted`` is the extraction
        method's with ``seed``."""
        raise NotImplementedError(f"{self.name} names no extraction_method")

    @property
    def track(self) -> str:
        return "given-k" if self.needs_k else "estimates-k"

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({params})"


def _validating(fit_predict: Callable) -> Callable:
    """``fit_predict`` that checks the hyperparameters first: a bad value fails in milliseconds
    with its name, whoever calls the method (the evaluator, a test, a notebook)."""

    @functools.wraps(fit_predict)
    def checked(self: ClusteringMethod, data: Trajectories, n_clusters: int | None = None,
                seed: int = 0, **kwargs: Any) -> np.ndarray:
        self.validate_params()
        return fit_predict(self, data, n_clusters, seed, **kwargs)

    return checked


def coerce_params(cls: type[ClusteringMethod], raw: dict[str, str]) -> dict[str, Any]:
    """Turn ``--param key=value`` strings into typed keyword arguments for ``cls``.

    A value is parsed like its default: bools accept true/false/1/0, numbers are parsed as the
    default's type, ``none`` gives None; defaults of None accept numbers or strings.
    """
    defaults = cls.param_defaults()
    typed: dict[str, Any] = {}
    for key, text in raw.items():
        if key not in defaults:
            known = ", ".join(defaults) or "none"
            raise MbbenchError(f"method {cls.name!r} has no hyperparameter {key!r}; known: {known}")
        typed[key] = _parse_like(key, text, defaults[key])
    return typed


def _parse_like(key: str, text: str, default: Any) -> Any:
    lowered = text.strip().lower()
    if lowered in ("none", "null"):
        return None
    try:
        if isinstance(default, bool):
            if lowered in ("true", "1", "yes"):
                return True
            if lowered in ("false", "0", "no"):
                return False
            raise ValueError(text)
        if isinstance(default, int):
            return int(text)
        if isinstance(default, float):
            return float(text)
    except ValueError:
        raise MbbenchError(
            f"hyperparameter {key}={text!r}: expected a {type(default).__name__}"
        ) from None
    if default is None:
        for parse in (int, float):
            try:
                return parse(text)
            except ValueError:
                pass
    return text


def parse_param_list(items: list[str] | None) -> dict[str, str]:
    """``["a=1", "b=x"]`` -> ``{"a": "1", "b": "x"}``, with a clear error for a bad item."""
    params: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise MbbenchError(f"--param {item!r}: expected key=value")
        params[key.strip()] = value.strip()
    return params
