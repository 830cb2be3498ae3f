"""Evaporative cooling of a wet surface: a heat sink on the top face that grows with the surface
temperature (:class:`EvaporationConfig` and the laws of the flux).

The flux leaving a wet surface at T_s into air at T_air and relative humidity RH is

    q_evap = f_wet h_m (rho_v,sat(T_s) - RH rho_v,sat(T_air)) L_v(T_s)       [W/m^2]

* h_m [m/s], the mass-transfer coefficient, from the convective coefficient h by the
  Chilton-Colburn (heat/mass transfer) analogy, h / h_m = rho_air c_p,air Le^(2/3) (Incropera et
  al., Fundamentals of Heat and Mass Transfer, 6th ed., Eq. 6.92), with Le = alpha_air / D_v =
  0.85 for water vapour in air near 300 K (alpha_air = 2.2e-5 m^2/s, D_v = 2.6e-5 m^2/s, ibid.
  Tables A.4 and A.8);
* rho_v,sat(T) = p_sat(T) / (R_v T_K), the vapour as an ideal gas (R_v = 461.5 J/(kg K)), with
  Buck's saturation vapour pressure over water, p_sat = 611.21 exp((18.678 - T/234.5) T / (257.14 +
  T)) Pa, T in degC (Buck 1981, J. Appl. Meteorol. 20:1527, in its 1996 revision; 0.05 % of the
  tabulated values from 0 to 100 degC);
* L_v(T) = 2.501e6 - 2361 T J/kg, T in degC (the linear fit of Rogers & Yau 1989, A Short Course
  in Cloud Physics, within 0.3 % of the steam tables from 0 to 100 degC);
* f_wet, the wet fraction of the surface: a tissue property (:attr:`lasertwin.physics.tissue.Tissue.wet_fraction`).

The sink is nonlinear in T_s; the solvers hold it over a tick at the tick's start temperature
(explicit).  Its slope d q_evap / d T_s is at most ~250 W/(m^2 K) below 60 degC for h <= 25
W/(m^2 K), and the surface of a semi-infinite block answers a flux step by 2 q sqrt(dt / (pi
kappa c_v)), 7e-5 K per W/m^2 over a 10 ms tick: the explicit loop gain is ~0.02, so the lag of
one tick is stable and its error small (docs/physics.md).

Off by default (``enabled=False``); the top face's effective coefficient
(:data:`lasertwin.physics.bioheat.EFFECTIVE_SURFACE_H_W_PER_M2_K`) already lumps evaporation in,
so a run with this sink on should give the top face its plain convective coefficient.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.jit import law
from lasertwin.exceptions import ParameterError

__all__ = [
    "AIR_DENSITY_KG_PER_M3", "AIR_HEAT_CAPACITY_J_PER_KG_K", "LEWIS_NUMBER", "VAPOUR_GAS_CONSTANT_J_PER_KG_K",
    "EvaporationConfig", "buck_exponent", "saturation_pressure_from_exp_pa", "saturation_pressure_pa",
    "vapour_density_kg_per_m3", "latent_heat_j_per_kg", "mass_transfer_m_per_s", "evaporation_flux_w_per_m2",
    "evaporation_coefficient_m_per_s", "air_vapour_density_kg_per_m3", "evaporation_flux_from_air",
    "evaporation_flux_from_pressure",
]

#: [kg/m^3] Dry air near 300 K and 1 atm (Incropera et al., Table A.4: 1.1614 at 300 K, 1.205 at 293 K).
AIR_DENSITY_KG_PER_M3 = 1.18
#: [J/(kg K)] Specific heat of air near 300 K (Incropera et al., Table A.4: 1007).
AIR_HEAT_CAPACITY_J_PER_KG_K = 1007.0
#: [-] Lewis number alpha/D of water vapour in air near 300 K (Incropera et al., Tables A.4, A.8).
LEWIS_NUMBER = 0.85
#: [J/(kg K)] Specific gas constant of water vapour (8.314 / 0.018015).
VAPOUR_GAS_CONSTANT_J_PER_KG_K = 461.5
_KELVIN = 273.15


@dataclass(frozen=True)
class EvaporationConfig:
    """The evaporative sink on the top face.

    Attributes:
        enabled: apply the sink (default False: today's numbers).
        convective_h_w_per_m2_k: the plain convective coefficient h of the Chilton-Colburn
            analogy [W/(m^2 K)], in [1, 200]; 15 for free/mixed convection over a bench top
            (free convection 5-25, docs/parameters.md).
        relative_humidity: of the room's air, in [0, 1] (0.5: indoor 30-60 %, ASHRAE 55).
        air_temperature_c: the room's air [degC] (None: the solver's ambient temperature).
    """

    enabled: bool = False
    convective_h_w_per_m2_k: float = 15.0
    relative_humidity: float = 0.5
    air_temperature_c: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ParameterError("evaporation.enabled", self.enabled, "True or False")
        check.in_range("evaporation.convective_h_w_per_m2_k", self.convective_h_w_per_m2_k, 1.0, 200.0, "W/(m^2 K)")
        check.in_range("evaporation.relative_humidity", self.relative_humidity, 0.0, 1.0)
        if self.air_temperature_c is not None:
            check.in_range("evaporation.air_temperature_c", self.air_temperature_c, -20.0, 60.0, "degC")


@law
def buck_exponent(t_c):
    """The exponent of Buck's (1996) saturation pressure at ``t_c`` [degC]: p_sat = 611.21 Pa x
    exp(this).  A law of its own so that a compiled pass over a map can take the exponentials
    in a loop of their own, apart from the divisions (which then vectorise)."""
    return (18.678 - t_c / 234.5) * (t_c / (257.14 + t_c))


@law
def saturation_pressure_from_exp_pa(exp_buck):
    """Buck's saturation pressure [Pa] from ``exp_buck`` = exp(:func:`buck_exponent`)."""
    return 611.21 * exp_buck


@law
def saturation_pressure_pa(t_c):
    """Buck's (1996) saturation vapour pressure over water [Pa] at ``t_c`` [degC] (floats or arrays)."""
    return saturation_pressure_from_exp_pa(np.exp(buck_exponent(t_c)))


@law
def vapour_density_kg_per_m3(pressure_pa, t_c):
    """Density of water vapour at partial pressure ``pressure_pa`` [Pa] and ``t_c`` [degC], ideal gas."""
    return pressure_pa / (VAPOUR_GAS_CONSTANT_J_PER_KG_K * (t_c + _KELVIN))


@law
def latent_heat_j_per_kg(t_c):
    """Latent heat of vaporisation of water at ``t_c`` [degC] (Rogers & Yau's linear fit)."""
    return 2.501e6 - 2361.0 * t_c


@law
def mass_transfer_m_per_s(h_w_per_m2_k):
    """h_m = h / (rho_air c_p,air Le^(2/3)) [m/s]: the Chilton-Colburn analogy."""
    return h_w_per_m2_k / (AIR_DENSITY_KG_PER_M3 * AIR_HEAT_CAPACITY_J_PER_KG_K * LEWIS_NUMBER ** (2.0 / 3.0))


@law
def evaporation_flux_w_per_m2(surface_c, h_w_per_m2_k, wet_fraction, relative_humidity, air_c):
    """q_evap [W/m^2] leaving a surface at ``surface_c`` [degC] (positive: cooling; negative:
    condensation below the dew point), for convective ``h_w_per_m2_k`` [W/(m^2 K)], the wet
    fraction, the air's relative humidity and temperature [degC]."""
    return evaporation_flux_from_air(surface_c, evaporation_coefficient_m_per_s(h_w_per_m2_k, wet_fraction),
                                     air_vapour_density_kg_per_m3(relative_humidity, air_c))


@law
def evaporation_coefficient_m_per_s(h_w_per_m2_k, wet_fraction):
    """f_wet h_m [m/s]: the part of q_evap that does not depend on the surface (one value per
    step, so that a pass over the surface evaluates only what varies cell by cell)."""
    return wet_fraction * mass_transfer_m_per_s(h_w_per_m2_k)


@law
def air_vapour_density_kg_per_m3(relative_humidity, air_c):
    """RH rho_v,sat(T_air) [kg/m^3]: the vapour density of the room's air."""
    return relative_humidity * vapour_density_kg_per_m3(saturation_pressure_pa(air_c), air_c)


@law
def evaporation_flux_from_air(surface_c, coefficient_m_per_s, air_vapour_kg_per_m3):
    """q_evap [W/m^2] of :func:`evaporation_flux_w_per_m2` from its surface-independent parts,
    ``coefficient_m_per_s`` (:func:`evaporation_coefficient_m_per_s`) and
    ``air_vapour_kg_per_m3`` (:func:`air_vapour_density_kg_per_m3`): the same operations in the
    same order, so the same bits."""
    return evaporation_flux_from_pressure(surface_c, saturation_pressure_pa(surface_c), coefficient_m_per_s,
                                          air_vapour_kg_per_m3)


@law
def evaporation_flux_from_pressure(surface_c, saturation_pa, coefficient_m_per_s, air_vapour_kg_per_m3):
    """q_evap [W/m^2] of :func:`evaporation_flux_from_air` given ``saturation_pa`` =
    :func:`saturation_pressure_pa` (``surface_c``): the rest of the same operations in the same
    order, for a pass that takes a map's exponentials in a loop of their own."""
    rho_s = vapour_density_kg_per_m3(saturation_pa, surface_c)
    return coefficient_m_per_s * (rho_s - air_vapour_kg_per_m3) * latent_heat_j_per_kg(surface_c)
