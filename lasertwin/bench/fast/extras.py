"""The axisymmetric solver's explicit corrections, one compiled kernel that both the Python
bench (through :meth:`lasertwin.bench.fast.axisym.AxisymSolver.step_power`) and the compiled loop
call, so their numbers are the same to the bit.

Each tick, from the state at the tick's start, it builds the cell powers [W] of

* the surface exchange on the top layer: the evaporative sink
  (:func:`lasertwin.physics.evaporation.evaporation_flux_w_per_m2`) and the fluctuating
  convection -dh (T_s - T_air) (:mod:`lasertwin.physics.air`), ring by ring;
* the Kirchhoff correction of kappa(T) = kappa0 (1 + beta theta), theta = T - T0:
  div(kappa grad T) = kappa0 lap theta + (kappa0 beta / 2) lap theta^2, the second term with the
  solver's own two-point conductances between cells, so that each interior face carries
  kappa at the face's mean theta times the gradient exactly and the correction sums to zero
  (no energy made or lost); the faces to the outside keep kappa0 (the boundary half cells);

projects them on the modes (prT P pz / c_v) and returns the tick's forcing gain_b + gain * s
for the exact modal step (the correction held constant over the tick, integrated through each
mode's own decay: for the stiff modes that is a fixed-point iteration of ratio ~ |beta theta|,
stable while |beta theta| < 1).  It also accumulates int s dt (for the ledger's closed-form face
losses) and the energy the exchange took out [J].
"""

from __future__ import annotations

import numpy as np
from numba import njit

from lasertwin.physics.evaporation import evaporation_flux_w_per_m2

__all__ = ["extra_source_kernel"]



@njit(cache=True, nogil=True)
def extra_source_kernel(c, pr, prT, pz, pzT, pz_top, area, dz, g_r, g_z, half_beta, inv_cv, gain_cv, gain_b, out,
                        sint, dt, t_ref_c, exchange, dh, energy):  # pragma: no cover - compiled
    """``exchange``: laid out as :data:`lasertwin.physics.exchange.EXCHANGE_FIELDS`.
    out <- gain_b + gain_cv * s (the tick's modal forcing), sint += dt s / c_v, energy[0] +=
    evaporation [J], energy[1] += fluctuating convection [J]; s the modes of the corrections'
    cell powers (module docstring) from the modal state ``c`` (nr, nz) at the tick's start."""
    nr, nz = c.shape
    power = np.zeros((nr, nz))
    evap_on = exchange[0] != 0.0
    air_on = exchange[5] != 0.0
    if evap_on or air_on:
        top = np.dot(pr, np.dot(c, pz_top))
        h = exchange[1] + dh
        if h < 0.0:
            h = 0.0
        for i in range(nr):
            ts = top[i] + t_ref_c
            if evap_on:
                q = evaporation_flux_w_per_m2(ts, h, exchange[2], exchange[3], exchange[4]) * area[i]
                power[i, 0] -= q
                energy[0] += dt * q
            if air_on:
                q = dh * (ts - exchange[6]) * area[i]
                power[i, 0] -= q
                energy[1] += dt * q
    if half_beta != 0.0:
        th = np.dot(np.dot(pr, c), pzT)
        sq = th * th
        for i in range(nr - 1):
            g = half_beta * g_r[i]
            for k in range(nz):
                f = g * dz[k] * (sq[i + 1, k] - sq[i, k])
                power[i, k] += f
                power[i + 1, k] -= f
        for i in range(nr):
            g = half_beta * area[i]
            for k in range(nz - 1):
                f = g * g_z[k] * (sq[i, k + 1] - sq[i, k])
                power[i, k] += f
                power[i, k + 1] -= f
    if half_beta != 0.0:
        s = np.dot(np.dot(prT, power), pz)
    else:  # the exchange alone loads the top layer only: s = (prT power[:, 0]) (x) pz[0, :]
        s = np.outer(np.dot(prT, np.ascontiguousarray(power[:, 0])), pz_top)
    for a in range(nr):
        for b in range(nz):
            out[a, b] = gain_b[a, b] + gain_cv[a, b] * s[a, b]
            sint[a, b] += dt * s[a, b] * inv_cv
