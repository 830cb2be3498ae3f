"""Input checks shared by every module: each raises :class:`ParameterError` naming the parameter,
the value and the allowed range, so that a rejected call leaves no state changed."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lasertwin.exceptions import ParameterError

__all__ = [
    "finite",
    "positive",
    "non_negative",
    "in_range",
    "array",
    "choice",
]


def _as_float(name: str, value: Any, allowed: str) -> float:
    if isinstance(value, bool):
        raise ParameterError(name, value, allowed, "a bool is not a number")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, allowed, "not a real number") from None
    if not math.isfinite(out):
        raise ParameterError(name, value, allowed, "not finite")
    return out


def finite(name: str, value: Any, unit: str = "") -> float:
    """Return ``value`` as a finite float."""
    return _as_float(name, value, f"a finite number{_unit(unit)}")


def positive(name: str, value: Any, unit: str = "") -> float:
    """Return ``value`` as a finite float > 0."""
    allowed = f"a finite number > 0{_unit(unit)}"
    out = _as_float(name, value, allowed)
    if out <= 0.0:
        raise ParameterError(name, value, allowed)
    return out


def non_negative(name: str, value: Any, unit: str = "") -> float:
    """Return ``value`` as a finite float >= 0."""
    allowed = f"a finite number >= 0{_unit(unit)}"
    out = _as_float(name, value, allowed)
    if out < 0.0:
        raise ParameterError(name, value, allowed)
    return out


def in_range(
    name: str,
    value: Any,
    lo: float,
    hi: float,
    unit: str = "",
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """Return ``value`` as a float in [lo, hi] (open ends where asked)."""
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    allowed = f"{left}{lo:g}, {hi:g}{right}{_unit(unit)}"
    out = _as_float(name, value, allowed)
    if out < lo or out > hi or (lo_open and out == lo) or (hi_open and out == hi):
        raise ParameterError(name, value, allowed)
    return out


def array(
    name: str,
    value: Any,
    shape: tuple[int | None, ...] | None = None,
    *,
    finite_only: bool = True,
    min_value: float | None = None,
    unit: str = "",
) -> np.ndarray:
    """Return ``value`` as a float64 array (a copy) of the given shape (None: any length)."""
    try:
        out = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError):
        raise ParameterError(name, value, f"an array of real numbers{_unit(unit)}") from None
    if shape is not None:
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        if out.ndim != len(shape) or any(s is not None and s != o for s, o in zip(shape, out.shape)):
            raise ParameterError(name, f"array of shape {out.shape}", f"shape {want}")
    if finite_only and not np.all(np.isfinite(out)):
        bad = out[~np.isfinite(out)].ravel()[0]
        raise ParameterError(name, f"array containing {bad}", f"finite values{_unit(unit)}")
    if min_value is not None and out.size and float(out.min()) < min_value:
        raise ParameterError(
            name, f"array with minimum {float(out.min()):g}", f"values >= {min_value:g}{_unit(unit)}"
        )
    return out


def integer(name: str, value: Any, low: int, allowed: str | None = None) -> int:
    """``value`` as an int >= ``low`` (a bool is not one); ``allowed`` words the range in the
    error (default "an integer >= low")."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ParameterError(name, value, allowed or f"an integer >= {low}")
    return int(value)


def seed(name: str, value: Any) -> int:
    """``value`` as a seed: an int >= 0 (the entropy of a ``numpy.random.SeedSequence``; a bool is
    not one)."""
    return integer(name, value, 0, "an integer >= 0")


def choice(name: str, value: Any, options: tuple[str, ...] | list[str]) -> str:
    """Return ``value`` if it is one of ``options``."""
    if value not in options:
        raise ParameterError(name, value, "one of " + ", ".join(repr(o) for o in options))
    return value


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""
