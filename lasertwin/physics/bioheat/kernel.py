"""The solver's per-step kernel over the stored modes: y <- decay y + qm gz + me ez (the laser's
and the top face's exchange's separable sources), top <- sum_z w_top y; fused and compiled by
numba, with the numpy reference version that gives the same numbers.

The decay is read as its two factors, decay_xy (nx, ny) times decay_z (k,) (exp(-Lambda dt) is
separable, Lambda a sum of the axes' rates): the pass streams the state and the top-cell weights
only, a third fewer bytes than with a 3-D decay, and within a trial's tick those bytes come from
memory (the camera, the arm and the rest of the tick evict them), so the pass runs at the
memory's speed."""

from __future__ import annotations

import numpy as np

try:  # numba fuses the per-step passes over the modes; numpy gives the same numbers, slower
    from numba import njit as _njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    _njit = None

__all__ = ["step_and_top", "step_and_top_numpy"]


def step_and_top_numpy(y: np.ndarray, decay_xy: np.ndarray, decay_z: np.ndarray, qm: np.ndarray, gz: np.ndarray,
                       me: np.ndarray, ez: np.ndarray, w_top: np.ndarray, top: np.ndarray) -> None:
    """y <- (decay_xy decay_z) * y + (qm gz + me ez) (lateral maps (nx, ny) times z profiles (k,));
    top <- sum_z w_top * y.  The reference version."""
    y *= decay_xy[:, :, None] * decay_z[None, None, :]
    y += qm[:, :, None] * gz[None, None, :] + me[:, :, None] * ez[None, None, :]
    nx, ny, k = y.shape
    top[:] = np.matmul(w_top.reshape(nx * ny, 1, k), y.reshape(nx * ny, k, 1)).reshape(nx, ny)


if _njit is not None:

    # Reassociation lets the compiler split the top-cell sum over the z modes into vector lanes
    # (a serial sum waits on each add: the pass ran at the adder's latency, not the memory's);
    # the result moves by rounding only (tested against the numpy reference).
    @_njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
    def step_and_top_fused(y, decay_xy, decay_z, qm, gz, me, ez, w_top, top):  # pragma: no cover - compiled
        nx, ny, k = y.shape
        for i in range(nx):
            for j in range(ny):
                q = qm[i, j]
                e = me[i, j]
                d = decay_xy[i, j]
                acc = 0.0
                for c in range(k):
                    v = y[i, j, c] * (d * decay_z[c]) + (q * gz[c] + e * ez[c])
                    y[i, j, c] = v
                    acc += w_top[i, j, c] * v
                top[i, j] = acc

    step_and_top = step_and_top_fused
else:  # pragma: no cover
    step_and_top = step_and_top_numpy
