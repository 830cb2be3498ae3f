"""The solver's per-step kernel over the modes: u <- decay u + q_m, top <- sum_z w_top u; fused
and compiled by numba, with the numpy reference version that gives the same numbers."""

from __future__ import annotations

import numpy as np

try:  # numba fuses the per-step passes over the modes; numpy gives the same numbers, slower
    from numba import njit as _njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    _njit = None

__all__ = ["step_and_top", "step_and_top_numpy"]


def step_and_top_numpy(u: np.ndarray, decay: np.ndarray, qm: np.ndarray, w_top: np.ndarray, top: np.ndarray) -> None:
    """u <- decay * u + qm (broadcast over z); top <- sum_z w_top * u.  The reference version."""
    u *= decay
    u += qm[:, :, None]
    nx, ny, k = u.shape
    top[:] = np.matmul(w_top.reshape(nx * ny, 1, k), u.reshape(nx * ny, k, 1)).reshape(nx, ny)


if _njit is not None:

    @_njit(cache=True, nogil=True)
    def step_and_top_fused(u, decay, qm, w_top, top):  # pragma: no cover - compiled
        nx, ny, k = u.shape
        for i in range(nx):
            for j in range(ny):
                q = qm[i, j]
                acc = 0.0
                for c in range(k):
                    v = u[i, j, c] * decay[i, j, c] + q
                    u[i, j, c] = v
                    acc += w_top[i, j, c] * v
                top[i, j] = acc

    step_and_top = step_and_top_fused
else:  # pragma: no cover
    step_and_top = step_and_top_numpy
