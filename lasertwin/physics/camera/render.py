"""The camera's per-frame passes over a block of pixels, compiled: the gather, the readout.

:class:`lasertwin.physics.camera.model.ThermalCamera` renders a frame as: each pixel's weighted
sum of the solver's cells it reads (its interpolation stencil), plus the table's share where the
ray misses the specimen; then (blur on) the detector radiance of that scene, the PSF applied in
radiance and the reading back; then the readout (:func:`readout_value`: NETD noise, the bias, the
quantisation step).  A frame of the controller's region is a few hundred pixels, so the numpy form
of these steps (a sparse product, two table lookups, the readout's four array operations) costs
more in allocations and calls than in arithmetic: :func:`gather_pass` and :func:`readout_pass` do
them in one pass each, into arrays the caller keeps.

Same numbers as the numpy form: the gather sums each pixel's stencil in its stored order from
0.0, as scipy's CSR product does, and the readout is one law (:func:`readout_value`) that the
numpy path (:meth:`ThermalCamera.apply_readout`) and the fast level's compiled frame call too.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from lasertwin.common.jit import law
from .radiometry import UniformTable, table_value

__all__ = ["EMPTY", "readout_value", "table_args", "gather_pass", "readout_pass"]

#: An empty float64 array: "none" for the passes' optional arrays (no table, background or noise).
EMPTY = np.empty(0)


def table_args(table: UniformTable | None) -> tuple:
    """A :class:`UniformTable`'s fields as the passes take them: (values, x0, inv_dx, slopes, top,
    root4); None: no table (the values pass through)."""
    if table is None:
        return EMPTY, 0.0, 1.0, EMPTY, 0.0, False
    return table.values, table.x0, table.inv_dx, table.slopes, table.top, table.root4


@law
def readout_value(value_c: float, noise: float, netd_k: float, bias_k: float, quantisation_k: float) -> float:
    """One pixel's readout of a noise-free reading ``value_c`` [degC]: + ``netd_k`` x ``noise`` (a
    standard normal; ``netd_k`` 0: none), + ``bias_k``, then rounded to the ``quantisation_k`` step
    (0: none)."""
    if netd_k > 0.0:
        value_c = value_c + noise * netd_k
    if bias_k != 0.0:
        value_c = value_c + bias_k
    if quantisation_k > 0.0:
        value_c = np.rint(value_c * (1.0 / quantisation_k)) * quantisation_k
    return value_c


@njit(cache=True, nogil=True)
def gather_pass(indices, weights, k, surface, background, table, x0, inv_dx, slopes, top, root4, out):  # pragma: no cover - compiled
    """Each pixel's scene into ``out`` (n,): the sum of its ``k`` stencil weights times the
    ``surface`` cells they index (flat (n * k,) arrays, pixel by pixel; unsigned indices, which
    spare a negative-index test per read; weights float32 or float64, each widened exactly to
    float64), plus ``background`` (n,) (empty: none), then through
    the :func:`table_value` table given (``table`` empty: the scene itself).  Returns the scenes'
    sum (NaN or inf when a value read was not finite)."""
    has_bg = background.size > 0
    has_table = table.size > 0
    total = 0.0
    for p in range(out.size):
        s = 0.0
        b = p * k
        for j in range(k):
            s += weights[b + j] * surface[indices[b + j]]
        if has_bg:
            s += background[p]
        total += s
        out[p] = table_value(s, x0, inv_dx, table, slopes, top, root4) if has_table else s
    return total


@njit(cache=True, nogil=True)
def readout_pass(values, table, x0, inv_dx, slopes, top, root4, noise, netd_k, bias_k, quantisation_k, out):  # pragma: no cover - compiled
    """Each pixel's reading into ``out`` (flat): ``values`` through the :func:`table_value` table
    given (``table`` empty: as they are), then :func:`readout_value` with its ``noise`` (empty when
    ``netd_k`` is 0)."""
    has_table = table.size > 0
    has_noise = noise.size > 0
    for p in range(out.size):
        v = table_value(values[p], x0, inv_dx, table, slopes, top, root4) if has_table else values[p]
        out[p] = readout_value(v, noise[p] if has_noise else 0.0, netd_k, bias_k, quantisation_k)
