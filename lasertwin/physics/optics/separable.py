"""A cell-averaged irradiance map held as a sum of outer products (:class:`SeparableIrradiance`).

A circular Gaussian spot's exact cell average on a rectilinear grid is one outer product
(:func:`lasertwin.physics.optics.cells.separable_factors`), and the trapezoidal mean of the spots
at a tick's two ends is a sum of two.  Kept in that form, the solver's lateral modal transform
Phi_x^T Q Phi_y is a product of (modes x k) and (k x modes) factors instead of two full matrix
products of the grid's size; the map itself is the same numbers (:meth:`to_map`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from numba import njit

from lasertwin.exceptions import ParameterError

__all__ = ["SeparableIrradiance", "SeparableStack"]


class SeparableIrradiance:
    """Q = sum_k x_k (x) y_k [W/m^2] on an (nx, ny) grid: ``x_factors`` (k, nx), ``y_factors``
    (k, ny), each finite and >= 0 (so is every cell).  Adding another gives the sum of their
    terms, adding a plain (nx, ny) map gives a plain map, and a number scales it.  Treat as
    read-only."""

    __slots__ = ("x_factors", "y_factors")
    __array_ufunc__ = None  # numpy defers to the operators below (map + this -> a map)

    def __init__(self, x_factors: Any, y_factors: Any) -> None:
        x = np.asarray(x_factors, dtype=np.float64)
        y = np.asarray(y_factors, dtype=np.float64)
        if x.ndim != 2 or y.ndim != 2 or x.shape[0] != y.shape[0] or x.shape[0] < 1:
            raise ParameterError("factors", f"shapes {x.shape} and {y.shape}", "(k, nx) and (k, ny) with k >= 1")
        _check_factors(x, y)
        self.x_factors, self.y_factors = x, y

    @classmethod
    def of_spot(cls, x_factor: np.ndarray, y_factor: np.ndarray) -> "SeparableIrradiance":
        """The one-term map of a spot from the (nx,) and (ny,) float64 factors that
        :func:`lasertwin.physics.optics.cells.separable_factors` made for it: finite and >= 0 by
        construction (erf differences of increasing edges, a power >= 0), so not checked again
        (the loop builds one a tick)."""
        return cls._trusted(x_factor[None, :], y_factor[None, :])

    @classmethod
    def _trusted(cls, x: np.ndarray, y: np.ndarray) -> "SeparableIrradiance":
        out = cls.__new__(cls)
        out.x_factors, out.y_factors = x, y
        return out

    @property
    def shape(self) -> tuple[int, int]:
        return (self.x_factors.shape[1], self.y_factors.shape[1])

    def to_map(self) -> np.ndarray:
        """The (nx, ny) map [W/m^2]."""
        x, y = self.x_factors, self.y_factors
        out = x[0][:, None] * y[0][None, :]
        for k in range(1, x.shape[0]):
            out += x[k][:, None] * y[k][None, :]
        return out

    def __add__(self, other: Any) -> Any:
        if type(other) is SeparableIrradiance:
            x, y, ox, oy = self.x_factors, self.y_factors, other.x_factors, other.y_factors
            if ox.shape[1] != x.shape[1] or oy.shape[1] != y.shape[1]:
                raise ParameterError("irradiance", f"shape {other.shape}", f"shape {self.shape}")
            return SeparableIrradiance._trusted(np.concatenate((x, ox)), np.concatenate((y, oy)))
        if isinstance(other, np.ndarray):
            return self.to_map() + other
        return NotImplemented

    __radd__ = __add__

    def __mul__(self, scale: Any) -> Any:
        if type(scale) is float or (isinstance(scale, (int, float)) and not isinstance(scale, bool)):
            s = float(scale)
            if not (s >= 0.0 and s < np.inf):
                raise ParameterError("scale", scale, "a finite number >= 0")
            return SeparableIrradiance._trusted(self.x_factors, self.y_factors * s)
        return NotImplemented

    __rmul__ = __mul__


class SeparableStack:
    """n cell-averaged maps, map k = sum_r x_kr (x) y_kr [W/m^2]: ``x_factors`` (n, r, nx),
    ``y_factors`` (n, r, ny), finite and >= 0, checked once for the whole stack (a path of
    sub-steps' sources, transformed in batched products).  Item k is map k as a
    :class:`SeparableIrradiance`.  Treat as read-only."""

    __slots__ = ("x_factors", "y_factors")

    def __init__(self, x_factors: Any, y_factors: Any) -> None:
        x = np.asarray(x_factors, dtype=np.float64)
        y = np.asarray(y_factors, dtype=np.float64)
        if x.ndim != 3 or y.ndim != 3 or x.shape[:2] != y.shape[:2] or x.shape[0] < 1 or x.shape[1] < 1:
            raise ParameterError("factors", f"shapes {x.shape} and {y.shape}", "(n, r, nx) and (n, r, ny) with n, r >= 1")
        _check_factors(x, y)
        self.x_factors, self.y_factors = x, y

    @property
    def shape(self) -> tuple[int, int]:
        """The maps' (nx, ny)."""
        return (self.x_factors.shape[2], self.y_factors.shape[2])

    def __len__(self) -> int:
        return self.x_factors.shape[0]

    def __getitem__(self, k: int) -> SeparableIrradiance:
        return SeparableIrradiance._trusted(self.x_factors[k], self.y_factors[k])


def _check_factors(x: np.ndarray, y: np.ndarray) -> None:
    """Raise ParameterError unless every factor is finite and >= 0 (one compiled pass each: the
    loop builds a map a tick)."""
    for name, f in (("x_factors", x), ("y_factors", y)):
        if not _finite_non_negative(f.reshape(-1)):
            raise ParameterError(name, "factors with a negative or non-finite value", "finite values >= 0")


@njit(cache=True, nogil=True)
def _finite_non_negative(values):  # pragma: no cover - compiled
    """True when every value is in [0, inf) (NaN is not)."""
    for v in values:
        if not (v >= 0.0 and v < np.inf):
            return False
    return True
