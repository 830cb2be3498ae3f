"""The solver's per-step kernel over the stored modes: y <- decay y + qm gz + me ez (the laser's
and the top face's exchange's separable sources), top <- sum_z w_top y; fused and compiled by
numba, with the numpy reference version that gives the same numbers.

The decay is read as its two factors, decay_xy (nx, ny) times decay_z (k,) (exp(-Lambda dt) is
separable, Lambda a sum of the axes' rates): the pass streams the state and the top-cell weights
only, a third fewer bytes than with a 3-D decay, and within a trial's tick those bytes come from
memory (the camera, the arm and the rest of the tick evict them), so the pass runs at the
memory's speed.  The state and the weights may be stored in float32 (half the bytes, the
solver's ``precision``): the update is then evaluated in float64 and rounded once as it is
stored, and the top-cell sum is taken in float64 over the stored values, so the only rounding
that builds up over steps is the storage's (:func:`top_of` is that sum for a stale map)."""

from __future__ import annotations

import numpy as np

try:  # numba fuses the per-step passes over the modes; numpy gives the same numbers, slower
    from numba import njit as _njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    _njit = None

__all__ = ["PRECISIONS", "step_and_top", "step_and_top_laser", "step_and_top_numpy", "top_of"]

#: The stored modal state's precision: "float64", or "float32" (half the bytes per step; the
#: update and the sums are evaluated in float64, the per-step transforms of the source and of
#: the top map in float32).
PRECISIONS = ("float64", "float32")


def step_and_top_numpy(y: np.ndarray, decay_xy: np.ndarray, decay_z: np.ndarray, qm: np.ndarray, gz: np.ndarray,
                       me: np.ndarray, ez: np.ndarray, w_top: np.ndarray, top: np.ndarray) -> None:
    """y <- (decay_xy decay_z) * y + (qm gz + me ez) (lateral maps (nx, ny) times z profiles (k,));
    top <- sum_z w_top * y.  The reference version (evaluated in float64, stored in y's dtype)."""
    y[...] = y * (decay_xy[:, :, None] * decay_z[None, None, :]) + (qm[:, :, None] * gz[None, None, :]
                                                                   + me[:, :, None] * ez[None, None, :])
    top[:] = top_of(w_top, y)


def top_of(w_top: np.ndarray, y: np.ndarray) -> np.ndarray:
    """sum_z w_top * y, (nx, ny) float64 (float32 operands are widened first: the sum of a
    float32 state is taken in float64)."""
    nx, ny, k = y.shape
    w, v = w_top.astype(np.float64, copy=False), y.astype(np.float64, copy=False)
    return np.matmul(w.reshape(nx * ny, 1, k), v.reshape(nx * ny, k, 1)).reshape(nx, ny)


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
                    y[i, j, c] = v  # rounded to y's dtype; the sum reads the stored value
                    acc += np.float64(w_top[i, j, c]) * np.float64(y[i, j, c])
                top[i, j] = acc

    @_njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
    def step_and_top_laser_fused(y, decay_xy, decay_z, qm, gz, w_top, top):  # pragma: no cover - compiled
        # step_and_top_fused without the exchange's source (me = 0 adds nothing): a fifth fewer
        # operations per mode, the same bits (the + 0.0 stands for the exchange's zero term, so
        # that the source is rounded before the decayed state is added, as there)
        nx, ny, k = y.shape
        for i in range(nx):
            for j in range(ny):
                q = qm[i, j]
                d = decay_xy[i, j]
                acc = 0.0
                for c in range(k):
                    s = q * gz[c] + 0.0
                    v = y[i, j, c] * (d * decay_z[c]) + s
                    y[i, j, c] = v
                    acc += np.float64(w_top[i, j, c]) * np.float64(y[i, j, c])
                top[i, j] = acc

    step_and_top = step_and_top_fused
    step_and_top_laser = step_and_top_laser_fused
else:  # pragma: no cover
    step_and_top = step_and_top_numpy

    def step_and_top_laser(y, decay_xy, decay_z, qm, gz, w_top, top):
        step_and_top_numpy(y, decay_xy, decay_z, qm, gz, np.zeros(qm.shape), np.zeros(gz.shape), w_top, top)
