"""Laws written once for both loops: a plain Python function that numba may also compile.

A per-tick law (a controller's update, the interlock's rules, the arm's motion, r(t), Eq. 2's
inverse, the gate, the frame queue's arrival, the validity limit) is defined once, in the module
that owns it, as a function on floats and numpy arrays.  The Python classes call it as it is;
the compiled loop (:mod:`lasertwin.loop.compiled`) calls the same function from numba code, which
:func:`law` makes possible (numba's ``register_jitable``: the function object is returned
unchanged, and numba compiles it wherever compiled code calls it).

A law therefore keeps to what numba compiles: floats, ints, bools, numpy arrays, :mod:`math`,
tuples, other laws; no dataclasses, no ``None``, no exceptions.  Its inputs are checked where they
are made (the classes' constructors and methods), not inside it.
"""

from __future__ import annotations

import math
from typing import Callable, TypeVar

from numba.extending import register_jitable

__all__ = ["law", "nan_if_none", "none_if_nan"]

F = TypeVar("F", bound=Callable)


def law(fn: F) -> F:
    """Mark ``fn`` as a law: callable from Python unchanged, and from numba-compiled code."""
    return register_jitable(fn)


def nan_if_none(value: float | None) -> float:
    """A Python-side "not yet" (None) as a law takes it: NaN (a law has no None)."""
    return math.nan if value is None else float(value)


def none_if_nan(value: float) -> float | None:
    """A law's NaN "not yet" back as the Python classes keep it: None."""
    return None if math.isnan(value) else float(value)
