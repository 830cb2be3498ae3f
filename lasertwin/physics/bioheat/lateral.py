"""The solver's lateral transforms between the top cells and the lateral modes
(:class:`LateralTransform`): to the modes, Phi_x^T Q Phi_y, and back to the cells, Phi_x C Phi_y^T.

On a mirror-symmetric axis (widths equal to their mirror image, equal face conductances: the
default grid's x and y) the modes alternate even and odd about the centre, and
:func:`lasertwin.physics.bioheat.modes.axis_modes` makes that exact (Phi(n-1-i, k) = (-1)^k
Phi(i, k), bit for bit).  A product with such a basis splits into two half-size products, the
even modes' with the sum of a row and its mirror and the odd modes' with their difference (or,
back to the cells, the half rows as the even part plus the odd and their mirrors as the even
minus the odd): half the multiply-adds, the same numbers up to rounding.  An axis without the
exact symmetry takes the plain product."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["LateralTransform", "mirror_parity"]


def mirror_parity(p: np.ndarray) -> bool:
    """Whether the basis ``p`` (cells x modes) is exactly even / odd about its centre, mode k with
    parity (-1)^k: p[n-1-i, k] == (-1)^k p[i, k] for every i and k."""
    n = p.shape[0]
    if p.ndim != 2 or p.shape[1] != n or n < 2:
        return False
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0).astype(p.dtype)
    return bool(np.array_equal(p[::-1], p * sign))


# The split's data movement, one compiled pass each, row by row (numpy's strided and reversed
# views cost more than the products save; the products read their operands transposed where a
# pass would have to transpose); every pass adds or moves values only.
@njit(cache=True, nogil=True)
def _fold_rows(q, s, d):  # pragma: no cover - compiled
    """s[r, j] = q[r, j] + q[r, n-1-j], d[r, j] = q[r, j] - q[r, n-1-j] for j < s.shape[1]."""
    rows, n = q.shape
    for r in range(rows):
        for j in range(s.shape[1]):
            a = q[r, j]
            b = q[r, n - 1 - j]
            s[r, j] = a + b
            d[r, j] = a - b


@njit(cache=True, nogil=True)
def _unfold_rows(even, odd, out_even, out_odd, interleaved):  # pragma: no cover - compiled
    """Row r of the result: even[r] + odd[r] on its first half, even[r] - odd[r] mirrored on the
    rest (a synthesis's even and odd parts); stored in out_even[r], or, ``interleaved``, in
    out_even[r // 2] (r even) or out_odd[r // 2] (r odd)."""
    n = out_even.shape[1]
    for r in range(even.shape[0]):
        if interleaved:
            t = out_even[r // 2] if r % 2 == 0 else out_odd[r // 2]
        else:
            t = out_even[r]
        for j in range(even.shape[1]):
            t[j] = even[r, j] + odd[r, j]
        for j in range(n // 2):
            t[n - 1 - j] = even[r, j] - odd[r, j]


@njit(cache=True, nogil=True)
def _unfold_rows_plus(even, odd, out, offset):  # pragma: no cover - compiled
    """_unfold_rows (not interleaved) with ``offset`` added to each value as it is stored: the
    bits of the unfold followed by an addition (a sum, then a sum; no product to fuse)."""
    n = out.shape[1]
    for r in range(even.shape[0]):
        t = out[r]
        for j in range(even.shape[1]):
            t[j] = (even[r, j] + odd[r, j]) + offset
        for j in range(n // 2):
            t[n - 1 - j] = (even[r, j] - odd[r, j]) + offset


class _Axis:
    """One axis's basis P (cells x modes) as the transforms read it: its transpose, and on an
    exactly mirrored axis its half rows split into the even and the odd modes."""

    __slots__ = ("p", "p_t", "split", "h", "m", "even_t", "odd_t", "even_in_t")

    def __init__(self, p: np.ndarray) -> None:
        self.p = p
        self.p_t = np.ascontiguousarray(p.T)
        self.p_t.setflags(write=False)
        self.split = mirror_parity(p)
        if self.split:
            n = p.shape[0]
            h = self.h = (n + 1) // 2  # the half rows (the centre one included when n is odd), the even modes
            self.m = n // 2  # the rows with a mirror image other than themselves, the odd modes
            even = p[:h, 0::2]
            self.even_t = np.ascontiguousarray(even.T)
            self.odd_t = np.ascontiguousarray(p[:h, 1::2].T)
            # to the modes, a row and its mirror are summed: the centre row is its own mirror, so
            # its weight is halved (exactly: a power of two)
            even_in = even.copy()
            if n % 2:
                even_in[h - 1] *= 0.5
            self.even_in_t = np.ascontiguousarray(even_in.T)


class LateralTransform:
    """The lateral transforms of the bases ``px``, ``py`` (cells x modes, Phi^T V Phi = I), in
    ``dtype`` (operands are cast to it; float32 is the solver's opt-in precision); split when both
    axes are exactly mirrored, else the plain products.  It holds read-only copies of the bases."""

    def __init__(self, px: np.ndarray, py: np.ndarray, dtype: np.dtype | type = np.float64) -> None:
        self.dtype = np.dtype(dtype)
        bases = []
        for p in (px, py):
            p = np.array(p, dtype=self.dtype, order="C")
            p.setflags(write=False)
            bases.append(_Axis(p))
        self._x, self._y = bases
        self._split = self._x.split and self._y.split

    @property
    def px_t(self) -> np.ndarray:
        """Phi_x^T in the transform's dtype."""
        return self._x.p_t

    @property
    def py(self) -> np.ndarray:
        """Phi_y in the transform's dtype."""
        return self._y.p

    @property
    def split(self) -> bool:
        """Whether the transforms take the split (mirror-symmetric) path."""
        return self._split

    def to_modes(self, q: np.ndarray) -> np.ndarray:
        """Phi_x^T ``q`` Phi_y (``q``: (nx, ny) cell values; a new array in the transform's dtype)."""
        q = np.ascontiguousarray(q, dtype=self.dtype)
        ax, ay = self._x, self._y
        if not self._split:
            return ax.p_t @ q @ ay.p
        nx, ny = q.shape
        s, d = np.empty((nx, ay.h), self.dtype), np.empty((nx, ay.h), self.dtype)
        _fold_rows(q, s, d)  # along y
        z_t = np.empty((ny, nx), self.dtype)  # (q Phi_y)^T
        np.matmul(ay.even_in_t, s.T, out=z_t[0::2])
        np.matmul(ay.odd_t, d.T, out=z_t[1::2])
        s, d = np.empty((ny, ax.h), self.dtype), np.empty((ny, ax.h), self.dtype)
        _fold_rows(z_t, s, d)  # along x
        out = np.empty((nx, ny), self.dtype)
        np.matmul(ax.even_in_t, s.T, out=out[0::2])
        np.matmul(ax.odd_t, d.T, out=out[1::2])
        return out

    def to_cells(self, c: np.ndarray, offset: float | None = None) -> np.ndarray:
        """Phi_x ``c`` Phi_y^T (``c``: (nx, ny) lateral modes; a new array in the transform's
        dtype); with ``offset``, Phi_x ``c`` Phi_y^T + ``offset`` in float64, the sum taken as the
        map is stored (the bits of the map in the transform's dtype, then numpy's float64 sum)."""
        c = np.ascontiguousarray(c, dtype=self.dtype)
        ax, ay = self._x, self._y
        if not self._split:
            out = ax.p @ c @ ay.p_t
            return out if offset is None else np.add(out, offset, dtype=np.float64)
        nx, ny = c.shape
        # W^T = (Phi_x c)^T by its even and its odd rows (the y modes)
        w_even, w_odd = np.empty((ay.h, nx), self.dtype), np.empty((ay.m, nx), self.dtype)
        _unfold_rows(c[0::2].T @ ax.even_t, c[1::2].T @ ax.odd_t, w_even, w_odd, True)
        even, odd = w_even.T @ ay.even_t, w_odd.T @ ay.odd_t
        if offset is not None and self.dtype == np.float64:
            out = np.empty((nx, ny))
            _unfold_rows_plus(even, odd, out, float(offset))
            return out
        out = np.empty((nx, ny), self.dtype)
        _unfold_rows(even, odd, out, out, False)
        return out if offset is None else np.add(out, offset, dtype=np.float64)

