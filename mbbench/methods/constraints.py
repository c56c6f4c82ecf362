"""Hyperparameter constraints, checked before any work (scikit-learn's ``_parameter_constraints``).

A method declares one table, ``parameter_constraints = {"name": [constraint, ...]}``; a value is
valid when it meets any of its constraints. :func:`validate_params` runs at the start of
``fit_predict`` (and in the evaluator before it), so a bad value fails in milliseconds with the
parameter's name, not after the first classifier has trained.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from mbbench.errors import MbbenchError
from mbbench.features import TAAT_KINDS


@dataclass(frozen=True)
class Interval:
    """A real or integral number in [low, high] (``closed`` says which ends are included)."""

    kind: type  # int or float (an int also passes as a float)
    low: float | None = None
    high: float | None = None
    closed: str = "both"  # "both", "left", "right" or "neither"

    def accepts(self, value: Any) -> bool:
        if isinstance(value, bool):
            return False
        if self.kind is int and not isinstance(value, numbers.Integral):
            return False
        if not isinstance(value, numbers.Real) or math.isnan(value):
            return False
        low_ok = self.low is None or (value >= self.low if self.closed in ("both", "left")
                                      else value > self.low)
        high_ok = self.high is None or (value <= self.high if self.closed in ("both", "right")
                                        else value < self.high)
        return low_ok and high_ok

    def __str__(self) -> str:
        left = "[" if self.closed in ("both", "left") else "("
        right = "]" if self.closed in ("both", "right") else ")"
        low = "-inf" if self.low is None else f"{self.low:g}"
        high = "inf" if self.high is None else f"{self.high:g}"
        return f"{'an int' if self.kind is int else 'a number'} in {left}{low}, {high}{right}"


@dataclass(frozen=True)
class Options:
    """One of a fixed set of values."""

    values: tuple

    def accepts(self, value: Any) -> bool:
        return any(value == v and type(value) is type(v) for v in self.values)

    def __str__(self) -> str:
        return "one of " + ", ".join(repr(v) for v in self.values)


@dataclass(frozen=True)
class OfType:
    """Any value of the given type(s), for example ``OfType(bool)`` or ``OfType(str)``."""

    types: type | tuple[type, ...]

    def accepts(self, value: Any) -> bool:
        return isinstance(value, self.types)

    def __str__(self) -> str:
        types = self.types if isinstance(self.types, tuple) else (self.types,)
        return "a " + " or ".join(t.__name__ for t in types)


NONE = Options((None,))
#: A count that must be at least 1.
POSITIVE_INT = [Interval(int, 1)]
Constraint = Interval | Options | OfType
#: The two hyperparameters of every method that clusters TAAT features (``features.taat``).
TAAT_CONSTRAINTS = {"standardise": [OfType(bool)], "feature": [Options(TAAT_KINDS)]}


def validate_params(owner: str, params: Mapping[str, Any],
                    constraints: Mapping[str, Sequence[Constraint]]) -> None:
    """Raise :class:`MbbenchError` naming the first hyperparameter that meets none of its
    constraints. Parameters without an entry are not checked."""
    for name, allowed in constraints.items():
        if name not in params:
            continue
        value = params[name]
        if not any(c.accepts(value) for c in allowed):
            wanted = " or ".join(str(c) for c in allowed)
            raise MbbenchError(f"{owner}: {name} must be {wanted}, got {value!r}")
