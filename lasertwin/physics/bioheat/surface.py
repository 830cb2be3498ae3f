"""The top-cell map's lateral modes from the solver's stored state (:func:`top_modes`): the stored
slow z modes' contraction plus the memoryless fast modes' share of the last sources, in one
compiled pass over the (nx, ny) map instead of numpy's products and sums, each with its own
temporary array (the map is read every step)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["top_modes"]


def top_modes(top_slow: np.ndarray, w_laser_fast: np.ndarray, qm: np.ndarray, w_exchange_fast: np.ndarray,
              me: np.ndarray | None) -> np.ndarray:
    """top_slow + w_laser_fast qm (+ w_exchange_fast me, when ``me`` is not None), a new (nx, ny)
    float64 array: numpy's ``top_slow + w_laser_fast * qm`` then ``+= w_exchange_fast * me`` to
    the bit (each product rounded, then each sum; no fused multiply-add)."""
    out = np.empty(top_slow.shape)
    if me is None:
        _laser(top_slow, w_laser_fast, qm, out)
    else:
        _both(top_slow, w_laser_fast, qm, w_exchange_fast, me, out)
    return out


@njit(cache=True, nogil=True)
def _laser(top_slow, w_laser_fast, qm, out):  # pragma: no cover - compiled
    nx, ny = out.shape
    for i in range(nx):
        for j in range(ny):
            out[i, j] = top_slow[i, j] + w_laser_fast[i, j] * qm[i, j]


@njit(cache=True, nogil=True)
def _both(top_slow, w_laser_fast, qm, w_exchange_fast, me, out):  # pragma: no cover - compiled
    nx, ny = out.shape
    for i in range(nx):
        for j in range(ny):
            v = top_slow[i, j] + w_laser_fast[i, j] * qm[i, j]
            out[i, j] = v + w_exchange_fast[i, j] * me[i, j]
