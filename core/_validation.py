"""Parameter constraints of learners, checked in one place at the start of ``fit``."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from core.errors import NotFittedError, ParameterError

__all__ = ["Interval", "Options", "SubsetOf", "validate_params", "check_params", "check_is_fitted"]


@dataclass(frozen=True)
class Interval:
    """A numeric range; ``kind`` is ``"int"`` or ``"real"``; closed ends unless ``open_*``."""

    kind: str
    low: float | None
    high: float | None
    open_low: bool = False
    open_high: bool = False
    step: int | None = None
    """With ``kind="int"``: the value is also a multiple of this."""

    def accepts(self, value: Any) -> bool:
        if isinstance(value, bool):
            return False
        if self.kind == "int" and not isinstance(value, numbers.Integral):
            return False
        if self.step is not None and int(value) % self.step:
            return False
        if not isinstance(value, numbers.Real) or math.isnan(float(value)):
            return False
        v = float(value)
        if self.low is not None and (v < self.low or (self.open_low and v == self.low)):
            return False
        above = self.high is not None and (v > self.high or (self.open_high and v == self.high))
        return not above

    def __str__(self) -> str:
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        left = "(" if self.open_low or self.low is None else "["
        right = ")" if self.open_high or self.high is None else "]"
        noun = "an int" if self.kind == "int" else "a float"
        multiple = "" if self.step is None else f", a multiple of {self.step}"
        return f"{noun} in {left}{lo}, {hi}{right}{multiple}"


@dataclass(frozen=True)
class Options:
    """One of a fixed set of values."""

    values: tuple[Any, ...]

    def accepts(self, value: Any) -> bool:
        return value in self.values

    def __str__(self) -> str:
        return "one of " + ", ".join(repr(v) for v in self.values)


@dataclass(frozen=True)
class SubsetOf:
    """A tuple or list of distinct values, each one of a fixed set (possibly empty)."""

    values: tuple[Any, ...]

    def accepts(self, value: Any) -> bool:
        return (isinstance(value, (tuple, list)) and len(set(value)) == len(value)
                and all(v in self.values for v in value))

    def __str__(self) -> str:
        return "a tuple of distinct values among " + ", ".join(repr(v) for v in self.values)


def _describe(constraint: Any) -> str:
    if constraint is None:
        return "None"
    if isinstance(constraint, type):
        return f"an instance of {constraint.__name__}"
    return str(constraint)


def _accepts(constraint: Any, value: Any) -> bool:
    if constraint is None:
        return value is None
    if isinstance(constraint, type):
        return isinstance(value, constraint)
    if callable(getattr(constraint, "accepts", None)):
        return bool(constraint.accepts(value))
    raise TypeError(f"unknown constraint {constraint!r}")


def validate_params(owner: str, constraints: Mapping[str, list[Any]],
                    params: Mapping[str, Any]) -> None:
    """Raise :class:`ParameterError` for the first parameter that no constraint accepts.

    The message reads "The 'k' parameter of StIsomap must be an int in [1, inf). Got 0 instead."
    """
    for name, allowed in constraints.items():
        value = params[name]
        if any(_accepts(c, value) for c in allowed):
            continue
        wanted = " or ".join(_describe(c) for c in allowed)
        raise ParameterError(
            f"The {name!r} parameter of {owner} must be {wanted}. Got {value!r} instead.")


def check_params(estimator: Any) -> None:
    """Validate a learner's parameters against its class-level ``_constraints`` table."""
    constraints = type(estimator)._constraints
    validate_params(type(estimator).__name__, constraints,
                    {k: getattr(estimator, k) for k in constraints})


def check_is_fitted(estimator: Any, attribute: str) -> None:
    """Raise :class:`NotFittedError` unless ``estimator`` has the learned ``attribute``."""
    if not hasattr(estimator, attribute):
        raise NotFittedError(
            f"This {type(estimator).__name__} is not fitted yet; call 'fit' first.")
