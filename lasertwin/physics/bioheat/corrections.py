"""The 3-D solver's explicit corrections: the top face's exchange with the room (evaporation, the
air's fluctuating h) and kappa(T) by Kirchhoff's transform, as cell powers [W] from the field at
a step's start, which :class:`lasertwin.physics.bioheat.BioheatSolver` holds over the step.

* Exchange: per top cell, q = q_evap(T_s, h + dh) + dh (T_s - T_air) [W/m^2] leaves the top layer
  (:func:`lasertwin.physics.evaporation.evaporation_flux_w_per_m2`; parameters laid out as
  :data:`lasertwin.physics.exchange.EXCHANGE_FIELDS`).  A flux into the top cells is separable in
  the modes (a lateral map times Phi_z(top)), so the solver steps it with the laser's source
  (:func:`exchange_modal_source` gives its lateral part), never as a 3-D array.
* kappa(T) = kappa0 (1 + beta theta), theta = T - T0: div(kappa grad T) = kappa0 lap theta +
  (kappa0 beta / 2) lap theta^2; the second term with the solver's two-point conductances between
  cells, so each interior face carries kappa at the face's mean theta times the gradient exactly
  and the correction sums to zero; the faces to the outside keep kappa0.  The modes integrate it
  exactly over the step, so the stiff (thin-cell) modes see a fixed-point iteration of ratio
  ~ |beta theta|: stable while |beta theta| < 1 (docs/physics.md).

The same arithmetic as :mod:`lasertwin.bench.fast.extras` (the axisymmetric form), in numpy.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from lasertwin.common.vexp import exp_map_in_place
from lasertwin.physics.evaporation import (air_vapour_density_kg_per_m3, buck_exponent, evaporation_coefficient_m_per_s,
                                           evaporation_flux_from_pressure, evaporation_flux_w_per_m2,
                                           saturation_pressure_from_exp_pa)
from .lateral import LateralTransform

__all__ = ["exchange_cell_power_w", "exchange_flux_w_per_m2", "exchange_modal_source", "kirchhoff_modal_source", "kirchhoff_power_w"]


def exchange_flux_w_per_m2(surface_c: np.ndarray, exchange: np.ndarray, dh_w_per_m2_k: float) -> tuple[np.ndarray, np.ndarray]:
    """(evaporation, fluctuating convection) fluxes [W/m^2] leaving the top cells at
    ``surface_c`` [degC] (zeros for a mechanism that is off)."""
    evap = np.zeros(surface_c.shape)
    air = np.zeros(surface_c.shape)
    if exchange[0] != 0.0:
        h = max(exchange[1] + dh_w_per_m2_k, 0.0)
        evap = evaporation_flux_w_per_m2(surface_c, h, exchange[2], exchange[3], exchange[4])
    if exchange[5] != 0.0:
        air = dh_w_per_m2_k * (surface_c - exchange[6])
    return evap, air


def kirchhoff_power_w(theta: np.ndarray, widths: tuple[np.ndarray, np.ndarray, np.ndarray], kappa: float,
                      half_beta: float) -> np.ndarray:
    """Cell powers [W] of (kappa beta / 2) lap theta^2 with two-point fluxes between the centres
    of cells of ``widths`` (dx, dy, dz) [m]; ``theta`` (nx, ny, nz) [K] above T0."""
    sq = theta * theta
    power = np.zeros(theta.shape)
    for axis, w in enumerate(widths):
        shape = [1, 1, 1]
        shape[axis] = w.size - 1
        # per-unit-area conductance between centres along the axis, times the face's area
        g = (half_beta * kappa / (0.5 * (w[1:] + w[:-1]))).reshape(shape)
        for other in {0, 1, 2} - {axis}:
            across = [1, 1, 1]
            across[other] = widths[other].size
            g = g * widths[other].reshape(across)
        flux = g * np.diff(sq, axis=axis)  # [W] into the lower cell from the upper one
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis], hi[axis] = slice(0, -1), slice(1, None)
        power[tuple(lo)] += flux
        power[tuple(hi)] -= flux
    return power


@njit(cache=True, nogil=True, error_model="numpy")
def exchange_cell_power_w(surface_c, exchange, dh_w_per_m2_k, cell_area_m2, out):  # pragma: no cover - compiled
    """The exchange's cell powers into the top cells, -(q_evap + q_air) x area [W], into ``out``
    over the top map [degC] (the laws of :func:`exchange_flux_w_per_m2`, cell by cell, the same
    operations in the same order); returns the (evaporation, fluctuating convection) power out [W].

    Compiled in passes over the map so that the loops without a call or a sum vectorise: Buck's
    exponents, their exponentials (:func:`lasertwin.common.vexp.exp_map_in_place`: libm's
    algorithm, vectorised), the flux's divisions, then the sums and the powers in the cells'
    order.  numba's numpy error model: a division by zero gives inf, as numpy's, instead of
    raising, which keeps the divisions free of a branch."""
    evap_on = exchange[0] != 0.0
    air_on = exchange[5] != 0.0
    nx, ny = surface_c.shape
    if evap_on:
        h = max(exchange[1] + dh_w_per_m2_k, 0.0)
        # the flux's parts that do not vary over the surface, once per pass (the same bits)
        coefficient = evaporation_coefficient_m_per_s(h, exchange[2])
        rho_air = air_vapour_density_kg_per_m3(exchange[3], exchange[4])
        for i in range(nx):
            for j in range(ny):
                out[i, j] = buck_exponent(surface_c[i, j])
        exp_map_in_place(out)
        for i in range(nx):
            for j in range(ny):
                out[i, j] = evaporation_flux_from_pressure(surface_c[i, j], saturation_pressure_from_exp_pa(out[i, j]),
                                                           coefficient, rho_air)
    evap_w = 0.0
    air_w = 0.0
    for i in range(nx):
        for j in range(ny):
            evap = out[i, j] if evap_on else 0.0
            air = dh_w_per_m2_k * (surface_c[i, j] - exchange[6]) if air_on else 0.0
            a = cell_area_m2[i, j]
            evap_w += evap * a
            air_w += air * a
            out[i, j] = -(evap + air) * a
    return evap_w, air_w


def exchange_modal_source(exchange: np.ndarray, dh_w_per_m2_k: float, surface_c: np.ndarray, cell_area_m2: np.ndarray,
                          lateral: LateralTransform) -> tuple[np.ndarray, np.ndarray]:
    """(the lateral modal transform Phi_x^T Q Phi_y [W] of the exchange's cell powers Q into the
    top cells, whose z profile in the modes is Phi_z(top) / c_v; the (evaporation, fluctuating
    convection) power out [W]) at the top map ``surface_c`` [degC] (``lateral``: the transforms
    of Phi_x, Phi_y)."""
    q = np.empty(surface_c.shape)
    energy_w = exchange_cell_power_w(surface_c, exchange, float(dh_w_per_m2_k), cell_area_m2, q)
    return lateral.to_modes(q), np.array(energy_w)


def kirchhoff_modal_source(theta: np.ndarray, bases: tuple[np.ndarray, ...], widths: tuple[np.ndarray, np.ndarray, np.ndarray],
                           kappa: float, half_beta: float) -> np.ndarray:
    """kappa(T)'s source in the modes (Phi_x, Phi_y, Phi_z = ``bases``) times c_v, from the field
    ``theta`` (nx, ny, nz) [K] above T0."""
    px, py, pz = bases
    return np.einsum("ia,jb,kc,ijk->abc", px, py, pz, kirchhoff_power_w(theta, widths, kappa, half_beta), optimize=True)
