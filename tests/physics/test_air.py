"""lasertwin.physics.air: the OU series' variance and correlation time against theory, its
exact discretisation, determinism per seed, and the config's checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.physics.air import AIR_STREAM, AirConfig, AirProcess, ou_step


def _series(sigma, tau, dt, n, seed=0):
    return AirProcess(AirConfig(h_rms_w_per_m2_k=sigma, time_scale_s=tau), dt, np.random.default_rng([seed, AIR_STREAM])).series(n)


def test_variance_and_correlation_time_match_the_ou_theory():
    """sigma 2, tau 0.1 s, dt 10 ms, 200 000 ticks (2000 s = 10 000 correlation times): the
    variance's standard error is sqrt(2 tau / T) = 1.4 %, tested within 6 % (4 sigma); the
    autocorrelation at lag tau (theory exp(-1) = 0.368) within 0.03 (standard error ~0.01)."""
    sigma, tau, dt = 2.0, 0.1, 0.01
    x = _series(sigma, tau, dt, 200_000)
    assert x.var() == pytest.approx(sigma**2, rel=0.06)
    assert abs(x.mean()) < 4.0 * sigma * math.sqrt(2.0 * tau / (x.size * dt))
    lag = int(round(tau / dt))
    xc = x - x.mean()
    rho = float(np.dot(xc[:-lag], xc[lag:]) / np.dot(xc, xc))
    assert rho == pytest.approx(math.exp(-1.0), abs=0.03)
    # the integral time scale: sum of the autocorrelation times dt, out to 5 tau
    acf = [float(np.dot(xc[:-j], xc[j:]) / np.dot(xc, xc)) if j else 1.0 for j in range(5 * lag)]
    assert (sum(acf) - 0.5) * dt == pytest.approx(tau * (1.0 - math.exp(-5.0)), rel=0.1)


def test_the_step_is_exact_for_any_tick():
    """With dt = tau the lag-one correlation is exp(-1), as for a fine tick (exact discretisation)."""
    x = _series(1.0, 1.0, 1.0, 40_000)
    xc = x - x.mean()
    assert float(np.dot(xc[:-1], xc[1:]) / np.dot(xc, xc)) == pytest.approx(math.exp(-1.0), abs=0.02)
    assert ou_step(2.0, 0.5, 3.0, -1.0) == 2.0 * 0.5 - 3.0


def test_series_is_the_same_however_it_is_read_and_per_seed():
    proc = AirProcess(AirConfig(h_rms_w_per_m2_k=2.0), 0.01, np.random.default_rng([7, AIR_STREAM]))
    one_by_one = np.array([proc.value(k) for k in range(3000)])
    np.testing.assert_array_equal(one_by_one, _series(2.0, 1.0, 0.01, 3000, seed=7))
    np.testing.assert_array_equal(_series(2.0, 1.0, 0.01, 3000, seed=7)[:100], one_by_one[:100])
    assert not np.array_equal(_series(2.0, 1.0, 0.01, 100, seed=8), one_by_one[:100])


@pytest.mark.parametrize("field, value", [("h_rms_w_per_m2_k", -1.0), ("time_scale_s", 0.0), ("air_temperature_c", 99.0)])
def test_config_refuses_out_of_range(field, value):
    with pytest.raises(ParameterError, match=field):
        AirConfig(**{field: value})
    assert not AirConfig().active
