"""The laser source (lasertwin.physics.laser): its limits and its slew, on exact arithmetic."""

from __future__ import annotations

import math

import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.physics.laser import LaserConfig, LaserSource


def test_slew_moves_at_the_rate_and_stops_at_the_request() -> None:
    src = LaserSource(LaserConfig(max_power_w=30.0, slew_w_per_s=300.0), power_w=1.0)
    # 300 W/s over a 10 ms frame: 3 W per frame, up and down
    assert src.slew(10.0, 0.01) == pytest.approx(4.0, abs=1e-12)
    assert src.slew(10.0, 0.01) == pytest.approx(7.0, abs=1e-12)
    assert src.slew(10.0, 0.01) == pytest.approx(10.0, abs=1e-12)
    assert src.slew(10.0, 0.01) == pytest.approx(10.0, abs=1e-12)  # reached: stays
    assert src.slew(8.5, 0.01) == pytest.approx(8.5, abs=1e-12)  # within one frame's step
    assert src.slew(0.0, 0.01) == pytest.approx(5.5, abs=1e-12)
    assert src.power_w == pytest.approx(5.5, abs=1e-12)


def test_output_never_exceeds_the_rated_power() -> None:
    src = LaserSource(LaserConfig(max_power_w=2.0), power_w=0.5)  # no slew limit
    assert src.slew(100.0, 0.01) == 2.0
    assert src.slew(1.25, 0.01) == 1.25  # an unlimited slew steps within the frame


def test_the_step_scales_with_the_frame() -> None:
    src = LaserSource(LaserConfig(slew_w_per_s=50.0), power_w=0.0)
    assert src.slew(30.0, 0.1) == pytest.approx(5.0, abs=1e-12)
    assert src.slew(30.0, 0.02) == pytest.approx(6.0, abs=1e-12)


@pytest.mark.parametrize("kw, name", [
    (dict(max_power_w=0.0), "max_power_w"), (dict(max_power_w=250.0), "max_power_w"),
    (dict(slew_w_per_s=0.0), "slew_w_per_s"), (dict(slew_w_per_s=-1.0), "slew_w_per_s"),
    (dict(slew_w_per_s=math.nan), "slew_w_per_s"), (dict(slew_w_per_s=True), "slew_w_per_s"),
])
def test_bad_limits_name_the_parameter(kw: dict, name: str) -> None:
    with pytest.raises(ParameterError, match=name):
        LaserConfig(**kw)


# -- the output's fluctuation (PowerNoise) --

import numpy as np  # noqa: E402

from lasertwin.physics.laser import PowerNoise, ou_step  # noqa: E402

DT_S = 0.01


def _fluctuation(seed: int, n: int, sigma: float = 0.05, tau_s: float = 0.1) -> np.ndarray:
    noise = PowerNoise(LaserConfig(power_noise_fraction=sigma, power_noise_time_s=tau_s), DT_S, np.random.default_rng([seed, 3]))
    return noise.series(n) - 1.0


def test_the_fluctuation_has_its_rms_and_correlation_time() -> None:
    sigma, tau = 0.05, 0.1
    n = 200_000
    x = _fluctuation(1, n, sigma, tau)
    a = math.exp(-DT_S / tau)
    # AR(1) sampling errors: var(s^2)/sigma^4 = 2 (1 + a^2) / ((1 - a^2) n) -> 1.0 %; 5 SE
    assert np.var(x) == pytest.approx(sigma**2, rel=0.05)
    xc = x - x.mean()
    corr = [float(np.dot(xc[:-lag], xc[lag:]) / np.dot(xc, xc)) for lag in (1, 10, 20)]
    # the correlation at a lag of m ticks is exp(-m dt / tau); its SE is below 0.005 here
    assert corr == pytest.approx([a, math.exp(-1.0), math.exp(-2.0)], abs=0.02)
    tau_fit = -10 * DT_S / math.log(corr[1])
    assert tau_fit == pytest.approx(tau, rel=0.06)


def test_the_fluctuation_leaves_the_mean_power_unbiased() -> None:
    sigma, tau, n = 0.05, 0.1, 200_000
    x = _fluctuation(2, n, sigma, tau)
    a = math.exp(-DT_S / tau)
    se = sigma * math.sqrt((1 + a) / (1 - a) / n)  # SE of an AR(1) mean: 5e-4
    assert abs(x.mean()) < 5 * se
    # and from a stationary start: the first value of many streams has the process's SD
    first = np.array([_fluctuation(s, 1, sigma, tau)[0] for s in range(2000)])
    assert abs(first.mean()) < 5 * sigma / math.sqrt(2000)
    assert first.std() == pytest.approx(sigma, rel=0.08)  # SE of an SD from 2000 draws: 1.6 %


def test_the_fluctuation_is_fixed_by_its_seed_and_draws_nothing_when_off() -> None:
    np.testing.assert_array_equal(_fluctuation(7, 100), _fluctuation(7, 100))
    assert not np.array_equal(_fluctuation(7, 100), _fluctuation(8, 100))
    rng = np.random.default_rng(0)
    noise = PowerNoise(LaserConfig(), DT_S, rng)
    assert [noise.step() for _ in range(5)] == [1.0] * 5
    assert rng.random() == np.random.default_rng(0).random()  # nothing was drawn
    assert not LaserConfig().noisy and LaserConfig(power_wander_fraction=0.01).noisy


def test_the_slow_wander_adds_to_the_fast_noise() -> None:
    cfg = LaserConfig(power_noise_fraction=0.03, power_noise_time_s=0.05, power_wander_fraction=0.04, power_wander_time_s=2.0)
    x = PowerNoise(cfg, DT_S, np.random.default_rng(3)).series(400_000) - 1.0
    # independent processes: the variances add (the slow one's n_eff ~ 1000: 5 % SE on its part)
    assert np.var(x) == pytest.approx(0.03**2 + 0.04**2, rel=0.2)


def test_an_ou_step_is_exact() -> None:
    # with z = 0 it decays as exp(-dt / tau); its increment's SD makes the variance stationary
    assert ou_step(0.1, math.exp(-0.5), 0.05, 0.0) == pytest.approx(0.1 * math.exp(-0.5), rel=1e-15)
    a = math.exp(-0.5)
    assert a * a * 0.05**2 + (0.05 * math.sqrt(1 - a * a)) ** 2 == pytest.approx(0.05**2, rel=1e-14)


def test_the_noise_settings_are_checked() -> None:
    with pytest.raises(ParameterError, match="power_noise_fraction"):
        LaserConfig(power_noise_fraction=-0.01)
    with pytest.raises(ParameterError, match="power_wander_time_s"):
        LaserConfig(power_wander_time_s=0.0)


def test_the_bench_delivers_the_same_mean_energy_with_noise() -> None:
    """A fixed d_f on the fast bench: the energy delivered over 10 s with the noise on averages to
    the energy without it (8 seeds; the ratio's SE ~ 0.2 %)."""
    from lasertwin.bench.config import BenchConfig
    from lasertwin.bench.fidelity import make_bench
    from lasertwin.bench.signals import Command
    from lasertwin.physics.safety import SafetyConfig

    def energy(laser: LaserConfig, seed: int) -> float:
        bench = make_bench(BenchConfig(fidelity="fast", laser=laser, seed=seed, safety=SafetyConfig(enabled=False)))
        cmd = Command(d_f_m=0.3)
        bench.reset(cmd)
        total = 0.0
        for _ in range(1000):
            bench.step(cmd)
            total += bench.last_truth.delivered_power_w * bench.frame_period_s
        return total

    plain = energy(LaserConfig(), 0)
    noisy = np.mean([energy(LaserConfig(power_noise_fraction=0.05, power_noise_time_s=0.05), s) for s in range(8)])
    assert noisy / plain == pytest.approx(1.0, abs=0.01)
