"""lasertwin.physics.evaporation: Buck's formula against tabulated saturation pressures, the
flux's closed form and size, its sign about the dew point, and the config's checks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from lasertwin.exceptions import ParameterError
from lasertwin.physics.evaporation import (EvaporationConfig, evaporation_flux_w_per_m2, latent_heat_j_per_kg,
                                           mass_transfer_m_per_s, saturation_pressure_pa, vapour_density_kg_per_m3)

# Saturation vapour pressure over water [Pa] (CRC Handbook of Chemistry and Physics, "Vapor
# pressure of water from 0 to 370 degC"; Wagner & Pruss 2002 for IAPWS-95)
TABLE_PA = {0.0: 611.29, 10.0: 1228.1, 20.0: 2339.3, 30.0: 4246.9, 40.0: 7384.9, 50.0: 12352.0, 60.0: 19946.0,
            80.0: 47414.0, 100.0: 101325.0}


@pytest.mark.parametrize("t_c", sorted(TABLE_PA))
def test_buck_matches_the_steam_table(t_c):
    """Buck's stated accuracy is 0.05 % from 0 to 50 degC; it drifts to 0.2 % at 100 degC."""
    tol = 5e-4 if t_c <= 50.0 else 2.5e-3
    assert saturation_pressure_pa(t_c) == pytest.approx(TABLE_PA[t_c], rel=tol)


def test_buck_works_on_arrays_as_on_floats():
    t = np.array([20.0, 50.0])
    np.testing.assert_array_equal(saturation_pressure_pa(t), [saturation_pressure_pa(20.0), saturation_pressure_pa(50.0)])


def test_vapour_density_and_latent_heat():
    # saturated vapour at 20 degC: 17.3 g/m^3; latent heat 2.454 MJ/kg at 20, 2.257 at 100 (steam tables)
    assert vapour_density_kg_per_m3(2339.3, 20.0) == pytest.approx(0.01730, rel=2e-3)
    assert latent_heat_j_per_kg(20.0) == pytest.approx(2.454e6, rel=1e-3)
    assert latent_heat_j_per_kg(100.0) == pytest.approx(2.257e6, rel=5e-3)


def test_flux_is_its_closed_form():
    h, ts, rh, ta, wet = 12.0, 45.0, 0.4, 23.0, 0.7
    hm = h / (1.18 * 1007.0 * 0.85 ** (2.0 / 3.0))
    rho_s = saturation_pressure_pa(ts) / (461.5 * (ts + 273.15))
    rho_a = rh * saturation_pressure_pa(ta) / (461.5 * (ta + 273.15))
    assert mass_transfer_m_per_s(h) == pytest.approx(hm, rel=1e-14)
    assert evaporation_flux_w_per_m2(ts, h, wet, rh, ta) == pytest.approx(wet * hm * (rho_s - rho_a) * (2.501e6 - 2361.0 * ts),
                                                                         rel=1e-14)


@pytest.mark.parametrize("h, at_50, at_30", [(10.0, 1634.0, 470.0), (25.0, 4084.0, 1176.0)])
def test_flux_size_in_a_room(h, at_50, at_30):
    """22 degC, 50 % RH: 1.6-4.1 kW/m^2 at 50 degC and 0.47-1.2 kW/m^2 at 30 degC for h 10-25."""
    assert evaporation_flux_w_per_m2(50.0, h, 1.0, 0.5, 22.0) == pytest.approx(at_50, rel=2e-3)
    assert evaporation_flux_w_per_m2(30.0, h, 1.0, 0.5, 22.0) == pytest.approx(at_30, rel=2e-3)


def test_flux_cools_above_the_dew_point_and_condenses_below():
    """The flux vanishes where the vapour densities meet, p_sat(T)/T_K = RH p_sat(T_air)/T_air,K:
    10.5 degC, 0.6 K below the dew point of 22 degC, 50 % RH (11.1 degC, where the pressures meet)."""
    dew = brentq(lambda t: evaporation_flux_w_per_m2(t, 10.0, 1.0, 0.5, 22.0), 0.0, 22.0)
    closed = brentq(lambda t: saturation_pressure_pa(t) / (t + 273.15) - 0.5 * saturation_pressure_pa(22.0) / 295.15, 0.0, 22.0)
    assert dew == pytest.approx(closed, abs=1e-9)
    assert 0.4 < brentq(lambda t: saturation_pressure_pa(t) - 0.5 * saturation_pressure_pa(22.0), 0.0, 22.0) - dew < 0.8
    assert evaporation_flux_w_per_m2(dew + 1.0, 10.0, 1.0, 0.5, 22.0) > 0.0
    assert evaporation_flux_w_per_m2(dew - 1.0, 10.0, 1.0, 0.5, 22.0) < 0.0
    assert evaporation_flux_w_per_m2(60.0, 10.0, 0.0, 0.5, 22.0) == 0.0  # a dry surface
    temps = np.linspace(15.0, 95.0, 81)
    assert np.all(np.diff(evaporation_flux_w_per_m2(temps, 10.0, 1.0, 0.5, 22.0)) > 0.0)


@pytest.mark.parametrize("field, value", [("convective_h_w_per_m2_k", 0.5), ("relative_humidity", 1.2),
                                          ("air_temperature_c", 80.0), ("enabled", 1)])
def test_config_refuses_out_of_range(field, value):
    with pytest.raises(ParameterError, match=field):
        EvaporationConfig(**{field: value})


def test_flux_from_its_surface_independent_parts_is_the_same_bits():
    # The solvers' pass over the surface evaluates f_wet h_m and RH rho_sat(T_air) once and the
    # rest per cell: the same operations in the same order, so the same flux to the bit, across
    # condensation (below the dew point), room and hot surfaces, and both h extremes.
    from lasertwin.physics.evaporation import (air_vapour_density_kg_per_m3, evaporation_coefficient_m_per_s,
                                               evaporation_flux_from_air)

    surface = np.linspace(-5.0, 95.0, 2001)
    for h, wet, rh, air in ((1.0, 1.0, 0.0, 20.0), (17.5, 0.7, 0.45, 21.3), (200.0, 0.3, 1.0, 35.0)):
        whole = evaporation_flux_w_per_m2(surface, h, wet, rh, air)
        split = evaporation_flux_from_air(surface, evaporation_coefficient_m_per_s(h, wet),
                                          air_vapour_density_kg_per_m3(rh, air))
        assert np.array_equal(whole, split)
        assert np.any(whole < 0.0) == (rh > 0.0)  # condensation below the dew point only in humid air
