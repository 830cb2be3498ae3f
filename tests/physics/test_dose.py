"""Thermal dose against closed forms (lasertwin.physics.dose)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.physics.dose import ARRHENIUS_SETS, GAS_CONSTANT_J_PER_MOL_K, ArrheniusConstants, DoseAccumulator, arrhenius_damage, arrhenius_rate_per_s, cem43_minutes, cem43_rate_per_s
from lasertwin.exceptions import ParameterError


@pytest.mark.parametrize("temp_c, expected_min", [
    (43.0, 10.0),          # 10 min at 43 degC is 10 equivalent minutes
    (44.0, 20.0),          # each kelvin above 43 doubles the rate (R = 0.5)
    (47.0, 160.0),
    (42.0, 2.5),           # each kelvin below quarters it (R = 0.25)
    (41.0, 0.625),
])
def test_cem43_constant_temperature_exact(temp_c: float, expected_min: float) -> None:
    n = 600
    hist = np.full((n, 3), temp_c)
    got = cem43_minutes(hist, 1.0)  # 600 s = 10 min
    np.testing.assert_allclose(got, expected_min, rtol=1e-12)


def test_cem43_step_history_is_sum_of_pieces() -> None:
    # 60 s at 45 degC, 120 s at 40 degC, 30 s at 50 degC: (4 + 2*0.25^3 + 0.5*2^7) min
    temps = np.array([45.0, 40.0, 50.0])
    dts = np.array([60.0, 120.0, 30.0])
    expected = 1.0 * 0.5 ** (43 - 45) + 2.0 * 0.25 ** (43 - 40) + 0.5 * 0.5 ** (43 - 50)
    np.testing.assert_allclose(cem43_minutes(temps, dts), expected, rtol=1e-12)
    # the same history on a 10 ms step
    fine = np.repeat(temps, (dts / 0.01).astype(int))
    np.testing.assert_allclose(cem43_minutes(fine, 0.01), expected, rtol=1e-9)


def test_arrhenius_constant_temperature_exact() -> None:
    c = ARRHENIUS_SETS["skin"]
    t_c = 60.0
    rate = c.a_per_s * math.exp(-c.ea_j_per_mol / (GAS_CONSTANT_J_PER_MOL_K * (t_c + 273.15)))
    got = arrhenius_damage(np.full((100, 2, 2), t_c), 0.5, "skin")
    np.testing.assert_allclose(got, rate * 50.0, rtol=1e-10)
    # Henriques' skin: Omega = 1 within seconds at 60 degC (Moritz & Henriques: a burn at 60 degC
    # takes seconds, at 50 degC minutes) -- a sanity check that A and Ea are a consistent pair.
    assert 0.3 < 1.0 / rate < 10.0
    rate50 = float(arrhenius_rate_per_s(50.0, c))
    assert 60.0 < 1.0 / rate50 < 3600.0


def test_arrhenius_step_history_and_liver_set() -> None:
    temps = np.array([50.0, 70.0])
    dts = np.array([20.0, 5.0])
    c = ARRHENIUS_SETS["liver"]
    k = [c.a_per_s * math.exp(-c.ea_j_per_mol / (GAS_CONSTANT_J_PER_MOL_K * (t + 273.15))) for t in temps]
    np.testing.assert_allclose(arrhenius_damage(temps, dts, c), k[0] * 20 + k[1] * 5, rtol=1e-10)
    # custom constants
    own = ArrheniusConstants("test", 1.0e10, 1.0e5)
    np.testing.assert_allclose(arrhenius_rate_per_s(37.0, own), 1e10 * math.exp(-1e5 / (GAS_CONSTANT_J_PER_MOL_K * 310.15)))


def test_accumulator_equals_one_shot() -> None:
    rng = np.random.default_rng(3)
    hist = 35.0 + 20.0 * rng.random((50, 4, 5))
    acc = DoseAccumulator((4, 5), "liver")
    for frame in hist:
        acc.add(frame, 0.1)
    np.testing.assert_allclose(acc.cem43_min, cem43_minutes(hist, 0.1), rtol=1e-12)
    np.testing.assert_allclose(acc.omega, arrhenius_damage(hist, 0.1, "liver"), rtol=1e-12)
    np.testing.assert_array_equal(acc.peak_c, hist.max(axis=0))
    assert acc.time_s == pytest.approx(5.0)


def test_rate_continuity_and_monotonic() -> None:
    t = np.linspace(30, 60, 301)
    r = cem43_rate_per_s(t)
    assert np.all(np.diff(r) > 0)
    assert cem43_rate_per_s(43.0) == pytest.approx(1 / 60)


@pytest.mark.parametrize("call", [
    lambda: cem43_minutes(np.array([np.nan]), 1.0),
    lambda: cem43_minutes(np.array([300.0]), 1.0),
    lambda: cem43_minutes(np.array([40.0, 41.0]), np.array([1.0])),
    lambda: cem43_minutes(np.array([40.0]), -1.0),
    lambda: arrhenius_damage(np.array([40.0]), 1.0, "bone"),
    lambda: ArrheniusConstants("x", -1.0, 1e5),
    lambda: DoseAccumulator((0, 3)),
    lambda: DoseAccumulator((2, 2)).add(np.zeros((3, 3)), 1.0),
])
def test_bad_input_raises(call) -> None:  # noqa: ANN001
    with pytest.raises(ParameterError):
        call()


def test_rejected_add_leaves_state() -> None:
    acc = DoseAccumulator((2,))
    acc.add(np.array([45.0, 50.0]), 1.0)
    before = (acc.cem43_min.copy(), acc.omega.copy(), acc.time_s)
    with pytest.raises(ParameterError):
        acc.add(np.array([45.0, np.inf]), 1.0)
    np.testing.assert_array_equal(acc.cem43_min, before[0])
    np.testing.assert_array_equal(acc.omega, before[1])
    assert acc.time_s == before[2]
